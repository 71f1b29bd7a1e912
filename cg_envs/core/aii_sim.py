"""Batched core of AII (Anti-Invasion Interception); the rules are specified in ``cg_envs/aii.py``.

Every array is batch-first. Movers (hunters, then invaders) share one position and one velocity array so that
one call integrates them all; ``hunter_pos`` / ``invader_pos`` etc. are views into it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cg_envs.core.batched import (
    BatchedSim,
    StepResult,
    check_positive_int,
    check_range,
    coerce_config,
    validate_config_kwargs,
)
from cg_envs.core.kinematics import clip_unit_norm, integrate, pairwise_sq_dist, sq_norm

REWARD_MODES = ("sparse", "intercept_bonus", "dense_diagnostic")


@dataclass(frozen=True)
class AIIConfig:
    """Constants of AII. Defaults are the reference values (the rules: :mod:`cg_envs.aii`)."""

    n_hunters: int = 15
    """Learning agents (the paper: n_A = 15)."""
    n_invaders: int = 5
    """Scripted invaders (n_I = n_A / 3 in the paper)."""
    n_landmarks: int = 6
    """Static landmarks to defend (n_L >= n_I in the paper)."""
    max_cycles: int = 140
    """Episode length; surviving it wins."""
    reward_mode: str = "sparse"
    """"sparse": only +1/-1 at the end (the paper); "intercept_bonus": also +0.05 per invader first held by >= 3;
    "dense_diagnostic": also a potential-based shaping term each step (``dense_scale``: closing in on invaders
    and pushing them from their goals pays): a diagnostic for learners, not the paper's benchmark."""
    intercept_bonus: float = 0.05
    """Bonus per invader in ``reward_mode="intercept_bonus"`` (reference config)."""
    dense_scale: float = 1.0
    """Shaping per unit of distance in ``reward_mode="dense_diagnostic"`` (ours, a diagnostic): each step adds
    ``dense_scale * (phi(t+1) - phi(t))`` with the potential ``phi = sum_i (d_i - c_i)``: ``d_i`` invader ``i``'s
    distance to its own goal landmark (pushing it away pays) and ``c_i`` the mean distance from invader ``i``
    to its ``min(3, H)`` nearest hunters (closing in on it pays; two hunters hold an invader off, three push it away).

    Potential-based with gamma = 1 (Ng, Harada & Russell 1999), so an episode's shaping telescopes to
    ``dense_scale * (phi(T) - phi(0))``. It is not policy-invariant here (the final potential is not zeroed,
    and PPO discounts with its own gamma < 1): it tells a learner which way to go, which is the point of a
    diagnostic. The approach term is needed because an unheld invader's path does not depend on the hunters:
    with the goal distance alone, an untrained policy, which rarely holds an invader, sees almost no signal.
    Why 1.0 (measured, ``baselines/configs/aii_tiny_dense.toml``, ippo, 3 minutes of training): at 0.05 the
    per-step signal of one hunter's action (at most ~0.0002) drowned in the end reward's and PPO's noise, and
    the training return drifted down (-1.04 to -1.13, 0% success); at 1.0 the evaluation success rose from 0%
    to 71% in the same 3 minutes. At 1.0 an episode's shaping (a mover covers at most ``max_speed * dt`` =
    0.06 per step; ``d_i`` starts at 3.0 to 5.4, ``c_i`` at a few units) is of the order of the +1/-1 end
    reward, so a return's sign no longer says win or loss: success is read from the win condition only."""
    push_per_hunter: float = 0.55
    """Each holding hunter removes this fraction of an invader's own force (reference value)."""
    hold_radius: float = 0.3
    """A hunter within this distance (inclusive) of an invader holds it."""
    kill_radius: float = 0.3
    """An invader within this distance (inclusive) of any landmark destroys it: the episode is lost."""
    dt: float = 0.1
    """Integration time step."""
    damping: float = 0.25
    """Fraction of velocity lost per step."""
    mass: float = 14.0
    """Mass of every mover (terminal speed (20 / 14) * 0.1 / 0.25 = 0.571)."""
    force_gain: float = 20.0
    """Force of a unit action."""
    max_speed: float = 0.6
    """Speed cap on the full 3-D norm (the reference caps only x-y; we do not copy that quirk)."""
    hunter_spawn: float = 1.25
    """Hunters spawn uniformly in the cube [-hunter_spawn, hunter_spawn]^3."""
    invader_spawn_min: float = 4.0
    """Invaders spawn at a distance in [invader_spawn_min, invader_spawn_max] from the origin."""
    invader_spawn_max: float = 4.4
    """See ``invader_spawn_min``."""
    invader_elevation: float = 0.35
    """Invader spawn elevation is uniform in (-invader_elevation * pi, invader_elevation * pi)."""
    landmark_radius: float = 1.0
    """Landmarks sit evenly on a ring of this radius in the plane z = 0, random phase per episode."""
    clear_factor: float = 1.11
    """The threat is cleared (win) once every invader is farther than clear_factor * invader_spawn_min."""

    def __post_init__(self) -> None:
        for name in ("n_hunters", "n_invaders", "n_landmarks", "max_cycles"):
            check_positive_int(name, getattr(self, name))
        if self.reward_mode not in REWARD_MODES:
            raise ValueError(f"reward_mode must be one of {REWARD_MODES}, got {self.reward_mode!r}")
        check_range("intercept_bonus", self.intercept_bonus, 0.0, 1.0)
        check_range("dense_scale", self.dense_scale, 0.0, 1.0)
        check_range("push_per_hunter", self.push_per_hunter, 0.0, 10.0)
        for name in ("hold_radius", "kill_radius", "dt", "mass", "force_gain", "max_speed", "hunter_spawn",
                     "landmark_radius"):
            check_range(name, getattr(self, name), 0.0, 1e6, low_open=True)
        check_range("damping", self.damping, 0.0, 1.0, low_open=True)
        check_range("invader_spawn_min", self.invader_spawn_min, 0.0, 1e6, low_open=True)
        check_range("invader_spawn_max", self.invader_spawn_max, self.invader_spawn_min, 1e6)
        check_range("invader_elevation", self.invader_elevation, 0.0, 0.5)
        check_range("clear_factor", self.clear_factor, 1.0, 1e6, low_open=True)

    @classmethod
    def from_kwargs(cls, **kwargs) -> AIIConfig:
        """Build a config, rejecting unknown keywords with the list of allowed ones."""
        validate_config_kwargs(cls, kwargs)
        return cls(**kwargs)

    @property
    def clear_distance(self) -> float:
        """Distance from the origin beyond which every invader must be for the threat to be cleared."""
        return self.clear_factor * self.invader_spawn_min

    @property
    def obs_dim(self) -> int:
        """Length of one hunter's observation (168 for the defaults)."""
        return 7 + 6 * (self.n_hunters - 1) + 7 * self.n_invaders + 7 * self.n_landmarks


class AIISim(BatchedSim):
    """``B`` AII episodes stepped together.

    Attributes:
        pos: mover positions, hunters then invaders, shape ``(B, H + I, 3)`` float64.
        vel: mover velocities, shape ``(B, H + I, 3)`` float64.
        hunter_pos, hunter_vel: views ``(B, H, 3)``.
        invader_pos, invader_vel: views ``(B, I, 3)``.
        landmark_pos: shape ``(B, L, 3)``.
        landmark_alive: shape ``(B, L)`` bool.
        invader_goal: landmark each invader heads for, chosen at reset, shape ``(B, I)`` int64.
        bonus_paid: invader already paid its intercept bonus, shape ``(B, I)`` bool.
        hold_count: hunters holding each invader at the start of the last step, shape ``(B, I)`` int64.

    Derived from these arrays on each call, by the rules ``step`` applies (consumers such as the CG targets
    and the renderer read them instead of re-deriving the rules): ``agent_pos`` / ``agent_vel``, ``holds()``,
    ``hold_counts()`` (now, unlike ``hold_count``), ``threat_cleared``, ``landmark_lost`` and ``won``.
    """

    act_dim = 3
    slot_arrays = (*BatchedSim.slot_arrays, "pos", "vel", "landmark_pos", "landmark_alive", "invader_goal",
                   "bonus_paid", "hold_count")

    def __init__(self, config: AIIConfig | None = None, n_envs: int = 1) -> None:
        self.config = cfg = coerce_config(config, AIIConfig)  # a dict of fields is accepted too
        self.n_agents = H = cfg.n_hunters
        I, L = cfg.n_invaders, cfg.n_landmarks  # noqa: E741 (entity-count names from the paper)
        self.max_cycles = cfg.max_cycles
        self.obs_dim = cfg.obs_dim
        self.state_dim = 6 * H + 7 * I + 4 * L + 1
        super().__init__(n_envs)
        B = self.n_envs
        self.pos = np.zeros((B, H + I, 3))
        self.vel = np.zeros((B, H + I, 3))
        self.landmark_pos = np.zeros((B, L, 3))
        self.landmark_alive = np.ones((B, L), dtype=bool)
        self.invader_goal = np.zeros((B, I), dtype=np.int64)
        self.bonus_paid = np.zeros((B, I), dtype=bool)
        self.hold_count = np.zeros((B, I), dtype=np.int64)
        self._build_obs_index()
        self._bind_buffers()

    def _bind_buffers(self) -> None:
        B, H = self.n_envs, self.config.n_hunters
        self.hunter_pos, self.invader_pos = self.pos[:, :H], self.pos[:, H:]
        self.hunter_vel, self.invader_vel = self.vel[:, :H], self.vel[:, H:]
        self._force = np.zeros(self.pos.shape)
        self._slot = np.arange(B)[:, None]
        self._table = np.zeros((B, self._tab_zero + 1), dtype=np.float32)
        self._buf_plus = np.empty((B, H * self.obs_dim), dtype=np.float32)
        self._buf_minus = np.empty((B, H * self.obs_dim), dtype=np.float32)

    # ----------------------------------------------------------------------------------------- reset
    def _reset_slot(self, b: int, rng: np.random.Generator) -> None:
        cfg = self.config
        H, I, L = cfg.n_hunters, cfg.n_invaders, cfg.n_landmarks  # noqa: E741
        # The draw order is part of the env's definition (seeded episodes must not change between versions).
        self.hunter_pos[b] = rng.uniform(-cfg.hunter_spawn, cfg.hunter_spawn, size=(H, 3))
        dist = rng.uniform(cfg.invader_spawn_min, cfg.invader_spawn_max, size=I)
        azim = rng.uniform(-np.pi, np.pi, size=I)
        elev = rng.uniform(-cfg.invader_elevation * np.pi, cfg.invader_elevation * np.pi, size=I)
        self.invader_pos[b] = dist[:, None] * np.stack(
            [np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)], axis=1
        )
        phase = rng.uniform(0.0, 2.0 * np.pi)
        ang = phase + 2.0 * np.pi * np.arange(L) / L
        self.landmark_pos[b] = cfg.landmark_radius * np.stack([np.cos(ang), np.sin(ang), np.zeros(L)], axis=1)
        self.vel[b] = 0.0
        self.landmark_alive[b] = True
        d2 = ((self.invader_pos[b][:, None, :] - self.landmark_pos[b][None, :, :]) ** 2).sum(-1)
        self.invader_goal[b] = d2.argmin(1)
        self.bonus_paid[b] = False
        self.hold_count[b] = 0

    # ----------------------------------------------------------------------------------------- derived views
    @property
    def agent_pos(self) -> np.ndarray:
        """Positions of the agents a controller moves (the hunters; ``hunter_pos``), shape ``(B, H, 3)``.

        The same name on every core (HCT: the workers), for code that serves both envs. A view, not a copy.
        """
        return self.hunter_pos

    @property
    def agent_vel(self) -> np.ndarray:
        """Velocities of the agents a controller moves (``hunter_vel``), shape ``(B, H, 3)``; a view."""
        return self.hunter_vel

    def holds(self) -> np.ndarray:
        """Hunter ``h`` is within ``hold_radius`` (inclusive) of invader ``i`` now, shape ``(B, H, I)`` bool."""
        return pairwise_sq_dist(self.hunter_pos, self.invader_pos) <= self.config.hold_radius**2

    def hold_counts(self) -> np.ndarray:
        """Hunters holding each invader now (``holds().sum(1)``), shape ``(B, I)`` int64.

        The step scales an invader's force by the counts at the start of the step (kept in ``hold_count``);
        observations and the state show the counts of the current positions.
        """
        return self.holds().sum(1)

    @property
    def threat_cleared(self) -> np.ndarray:
        """Every invader is farther than ``clear_distance`` from the origin, shape ``(B,)`` bool."""
        return np.all(sq_norm(self.invader_pos) > self.config.clear_distance**2, axis=1)

    @property
    def landmark_lost(self) -> np.ndarray:
        """A landmark has been destroyed (the episode is lost), shape ``(B,)`` bool."""
        return ~np.all(self.landmark_alive, axis=1)

    @property
    def won(self) -> np.ndarray:
        """No landmark lost, and the threat is cleared or ``max_cycles`` steps are survived, shape ``(B,)`` bool.

        The step's success rule read on the current state. The step itself judges the loss by the landmarks
        destroyed in that step; in a state reached by stepping those are the only destroyed ones, so the two
        agree there (a hand-edited state may differ).
        """
        return ~self.landmark_lost & (self.threat_cleared | (self.t >= self.config.max_cycles))

    def dense_potential(self) -> np.ndarray:
        """The potential of ``reward_mode="dense_diagnostic"`` on the current state, shape ``(B,)``.

        ``phi = sum_i (d_i - c_i)``: ``d_i`` invader ``i``'s distance to its own goal landmark, ``c_i`` the mean
        distance from invader ``i`` to its ``min(3, H)`` nearest hunters (see ``AIIConfig.dense_scale``).
        """
        goal = self.landmark_pos[self._slot, self.invader_goal]  # (B, I, 3)
        d = np.sqrt(sq_norm(goal - self.invader_pos))  # (B, I)
        k = min(3, self.config.n_hunters)
        dist = np.sqrt(pairwise_sq_dist(self.invader_pos, self.hunter_pos))  # (B, I, H)
        nearest = np.partition(dist, k - 1, axis=-1)[..., :k]  # (B, I, k): the k smallest, unordered
        return (d - nearest.mean(-1)).sum(1)

    # ----------------------------------------------------------------------------------------- step
    def _step(self, actions: np.ndarray) -> StepResult:
        cfg = self.config
        H = cfg.n_hunters
        dense = cfg.reward_mode == "dense_diagnostic"
        phi = self.dense_potential() if dense else None  # (B,), phi(t) on the start-of-step positions
        # 1. hold counts from the positions at the start of the step
        n_hold = self.hold_counts()
        self.hold_count = n_hold
        # 2. forces: hunters from their (norm-clipped) actions, invaders toward their landmark
        self._force[:, :H] = clip_unit_norm(actions) * cfg.force_gain
        goal = self.landmark_pos[self._slot, self.invader_goal]  # (B, I, 3)
        to_goal = goal - self.invader_pos
        norm = np.sqrt(sq_norm(to_goal))
        push = (1.0 - cfg.push_per_hunter * n_hold) * cfg.force_gain / np.maximum(norm, 1e-12)
        np.multiply(to_goal, push[..., None], out=self._force[:, H:])  # factor not clamped: n >= 4 pushes harder
        # 3. integrate all movers
        integrate(self.pos, self.vel, self._force, mass=cfg.mass, dt=cfg.dt, damping=cfg.damping,
                  max_speed=cfg.max_speed)
        # 4. end tests on the new positions: a loss beats a win in the same step
        hit = pairwise_sq_dist(self.invader_pos, self.landmark_pos) <= cfg.kill_radius**2  # (B, I, L)
        destroyed = np.any(hit, axis=1)  # (B, L)
        self.landmark_alive &= ~destroyed
        loss = destroyed.any(1)
        win = ~loss & (self.threat_cleared | (self.t >= cfg.max_cycles))
        reward = win.astype(np.float64) - loss
        if cfg.reward_mode == "intercept_bonus":
            newly = (n_hold >= 3) & ~self.bonus_paid
            self.bonus_paid |= newly
            reward += cfg.intercept_bonus * newly.sum(1)
        elif dense:  # potential-based shaping, gamma = 1 (``AIIConfig.dense_scale``), the last step included
            reward += cfg.dense_scale * (self.dense_potential() - phi)
        return StepResult(reward=reward, terminated=loss | win, success=win)

    # ----------------------------------------------------------------------------------------- views
    def _build_obs_index(self) -> None:
        """Precompute the observation as a difference of two gathers from a per-slot entity table.

        Row ``k`` of hunter ``i``'s observation is ``table[idx_plus[i, k]] - table[idx_minus[i, k]]``, where
        the table holds every entity's features and a trailing zero. Two ``np.take`` calls into preallocated
        buffers and one subtraction build the whole ``(B, H, obs_dim)`` array with long contiguous inner
        loops; writing small strided per-entity records was measured 3x slower here. The loops below run
        once at construction.
        """
        cfg = self.config
        H, I, L = cfg.n_hunters, cfg.n_invaders, cfg.n_landmarks  # noqa: E741
        self._tab_inv = 6 * H
        self._tab_lm = self._tab_inv + 7 * I
        self._tab_time = self._tab_lm + 7 * L
        self._tab_zero = self._tab_time + 1
        plus = np.zeros((H, self.obs_dim), dtype=np.int64)
        minus = np.full((H, self.obs_dim), self._tab_zero, dtype=np.int64)
        for i in range(H):
            own = np.arange(6 * i, 6 * i + 6)
            plus[i, 0:6], plus[i, 6] = own, self._tab_time
            o = 7
            for j in (j for j in range(H) if j != i):
                plus[i, o : o + 6], minus[i, o : o + 6] = np.arange(6 * j, 6 * j + 6), own
                o += 6
            for base in [self._tab_inv + 7 * k for k in range(I)] + [self._tab_lm + 7 * k for k in range(L)]:
                plus[i, o : o + 7], minus[i, o : o + 6] = np.arange(base, base + 7), own
                o += 7
        self._idx_plus, self._idx_minus = plus.ravel(), minus.ravel()

    def observations(self, out: np.ndarray | None = None) -> np.ndarray:
        """Egocentric observation of every hunter (layout in ``cg_envs/aii.py``).

        Args:
            out: optional ``(B, H, obs_dim)`` float32 array to write into (saves the allocation and its page
                faults, ~15% of the cost at B = 64).

        Returns:
            Shape ``(B, H, obs_dim)`` float32: ``out``, or a new array.
        """
        cfg = self.config
        B, H, I, L = self.n_envs, cfg.n_hunters, cfg.n_invaders, cfg.n_landmarks  # noqa: E741
        tab = self._table
        hunters = tab[:, : self._tab_inv].reshape(B, H, 6)
        hunters[..., 0:3], hunters[..., 3:6] = self.hunter_pos, self.hunter_vel
        inv = tab[:, self._tab_inv : self._tab_lm].reshape(B, I, 7)
        inv[..., 0:3], inv[..., 3:6] = self.invader_pos, self.invader_vel
        inv[..., 6] = self.hold_counts() / 3.0
        lm = tab[:, self._tab_lm : self._tab_time].reshape(B, L, 7)
        lm[..., 0:3], lm[..., 6] = self.landmark_pos, self.landmark_alive  # columns 3:6 stay 0 (static)
        tab[:, self._tab_time] = self.t / cfg.max_cycles
        np.take(tab, self._idx_plus, axis=1, out=self._buf_plus, mode="clip")  # valid indices; not "raise": no buffer
        np.take(tab, self._idx_minus, axis=1, out=self._buf_minus, mode="clip")
        if out is None:
            out = np.empty((B, H, self.obs_dim), dtype=np.float32)
        elif out.shape != (B, H, self.obs_dim) or out.dtype != np.float32 or not out.flags.c_contiguous:
            raise ValueError(f"out must be C-contiguous float32 {(B, H, self.obs_dim)}, got {out.dtype} {out.shape}")
        np.subtract(self._buf_plus, self._buf_minus, out=out.reshape(B, H * self.obs_dim))
        return out

    def state(self) -> np.ndarray:
        """Global entity table, flattened: hunters (pos, vel) x H, invaders (pos, vel, holders / 3) x I,
        landmarks (pos, alive) x L, time fraction.

        Returns:
            Shape ``(B, 6H + 7I + 4L + 1)`` float32.
        """
        cfg = self.config
        B = self.n_envs
        hunters = np.concatenate([self.hunter_pos, self.hunter_vel], axis=-1).reshape(B, -1)
        holders = self.hold_counts()[..., None] / 3.0
        invaders = np.concatenate([self.invader_pos, self.invader_vel, holders], axis=-1).reshape(B, -1)
        landmarks = np.concatenate([self.landmark_pos, self.landmark_alive[..., None]], axis=-1).reshape(B, -1)
        time = (self.t / cfg.max_cycles)[:, None]
        return np.concatenate([hunters, invaders, landmarks, time], axis=1).astype(np.float32)
