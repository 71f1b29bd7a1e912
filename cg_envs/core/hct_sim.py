"""Batched core of HCT (Hazardous Cargo Transport): the exact rules, spaces and array layouts.

The user-facing summary is the docstring of :mod:`cg_envs.hct`; this docstring is the precise specification
the code implements. Every array is batch-first: ``B`` env slots, ``N`` workers,
``C`` cargos, ``d`` = ``dim`` coordinates.

Agents and actions
------------------
``N = n_workers`` learning workers (default 50). A worker's action is a real vector of shape ``(d,)``; a
vector with norm above 1 is scaled to unit norm (``clip_unit_norm``) and the worker pushes with force
``force_gain * u``. Actions of attached workers are not forces: they vote on their cargo's direction.
Actions of destroyed workers are ignored.

Start state (drawn from the slot's generator at reset, in this order)
----------------------------------------------------------------------
1. Layout: ``2C + 1`` points evenly spaced on a circle of radius ``layout_radius`` = 1.3 around the
   origin, at angles ``2 pi k / (2C + 1)`` (no random phase; for ``dim=3`` the circle lies in the plane
   z = 0). ``rng.permutation(2C + 1)`` shuffles them: cargo ``c`` sits on shuffled point ``c``, destination
   ``c`` (cargo c's own) on shuffled point ``C + c``; the last point is unused.
2. Weights: integers summing to ``W = int(weight_fraction * n_workers)`` (Python's ``int`` of the float
   product, so it truncates: 0.29 * 100 gives 28). Each cargo gets the base
   ``floor(0.4 W / C)`` (computed exactly as ``2W // 5C``); the rest ``R = W - C * base`` is split into
   ``C`` non-negative parts by a uniformly random weak composition (stars and bars: ``C - 1`` distinct bar
   positions out of ``R + C - 1`` drawn with ``rng.choice(..., replace=False)`` and sorted; the parts are
   the gaps). Defaults: W = 40, base 4, weights 4..28.
3. Workers (no randomness): on a grid of spacing ``grid_spacing`` = 0.1, at rest, free. For ``dim=2`` the
   grid has ``ceil(sqrt(N))`` columns; worker ``i`` sits at column ``i % cols`` (x), row ``i // cols`` (y).
   For ``dim=3`` it is a cube of side ``s = ceil(cbrt(N))``: x = ``i % s``, y = ``(i // s) % s``,
   z = ``i // s^2``. The grid points used are then shifted so that their bounding box is centred on the
   origin. Worker ``i`` always starts at grid point ``i`` (defaults: 8 columns, 7 rows, the last row short).

Dynamics: the order inside a step
---------------------------------
1. Carry: a cargo that was full (``cargo_count == cargo_weight``) at the end of the previous step and is not
   delivered moves exactly ``cargo_speed`` = 0.05 along the unit vector of the mean of its attached workers'
   clipped actions (zero-safe: a zero mean leaves it in place). Its workers move with it: snapped onto the
   cargo, velocity set to the cargo's (displacement / dt). The first step a cargo is in this full state pays
   ``start_reward`` = +0.1 once, even if its mean direction is zero.
2. Free live workers integrate: ``v <- v (1 - damping) + (F / mass) dt``, speed capped at ``max_speed``,
   ``x <- x + v dt`` (mass 15: terminal speed 0.533; the cap 3.75 never binds).
3. Attach: a free live worker within ``attach_radius`` = 0.07 (inclusive) of an undelivered cargo that has
   seats left (``cargo_count < cargo_weight``) attaches to the nearest such cargo (ties: lowest cargo index).
   When more workers pick a cargo than it has seats left, the lowest agent indices win; the others stay free
   this step and try again next step. An attaching worker is snapped onto the cargo with zero velocity and
   never detaches. So a cargo filled at step t first moves (and pays its +0.1) at step t + 1.
4. Deliver: an undelivered cargo within ``deliver_radius`` = 0.07 (inclusive) of its destination is
   delivered: ``deliver_reward`` = +0.1; its attached workers are destroyed (``alive`` False). Destroyed
   workers stay where they are with zero velocity, are never moved again and their actions are ignored.

Rewards and episode end
-----------------------
The reward is a team reward, one number per slot. +0.1 when a cargo first moves, +0.1 when it is delivered,
and ``success_reward`` = +1 when every cargo is delivered: the episode ends with success (maximum return
``0.2 C + 1`` = 1.8). Otherwise when step ``max_cycles`` = 150 ends with a cargo undelivered the cargo leaks:
the episode ends (``terminated``) without success. A delivery on the last step still counts. Episodes are
never truncated (the time fraction is observed).

Observation of worker i (float32, egocentric; ``o_c = 2d + C + 1``, ``o_d = o_c + C (d + 4)``,
``o_w = o_d + C d``; defaults in brackets, N = 50, C = 4, d = 2)
---------------------------------------------------------------------------------------------------

| offset [defaults] | size | content |
|---|---|---|
| ``0`` [0] | d | own position |
| ``d`` [2] | d | own velocity |
| ``2d`` [4] | C | one-hot of the cargo it is attached to (all zero while free) |
| ``2d + C`` [8] | 1 | time fraction ``t / max_cycles`` |
| ``o_c + c (d + 4)`` [9 + 6c] | d | cargo c position minus own position |
| ... ``+ d`` | 1 | cargo c weight / N |
| ... ``+ d + 1`` | 1 | cargo c seats still needed, (weight - attached) / N |
| ... ``+ d + 2`` | 1 | cargo c moving flag (full and not delivered: it moves next step) |
| ... ``+ d + 3`` | 1 | cargo c delivered flag |
| ``o_d + c d`` [33 + 2c] | d | destination c position minus own position |
| ``o_w + m (d + 2)`` [41 + 4m] | d | m-th other worker (index order, skipping i) position minus own |
| ... ``+ d`` | 1 | its attached flag |
| ... ``+ d + 1`` | 1 | its alive flag |

``obs_dim = 2d + C + 1 + C (d + 4) + C d + (N - 1)(d + 2)`` = 237 for the defaults. A destroyed other worker
reads all zeros (relative position 0, attached 0, alive 0), so it never looks like a free worker standing on
you. The row of a destroyed worker itself is all zeros. ``HCTSim.obs_offsets`` holds these offsets;
:mod:`cg_envs.core.hct_obs` builds this layout and the state below.

State (float32, the global entity table flattened; ``state_dim`` = 491 for the defaults)
----------------------------------------------------------------------------------------
Time fraction (1); then per worker: position (d), velocity (d), one-hot of its cargo (C), alive (1), all zero
for a destroyed worker; per cargo: position (d), velocity of its last step (d), weight / N, still needed / N,
moving, delivered; per destination: position (d).

Where we follow the reference code over the paper's text
--------------------------------------------------------
* ``dim=2`` by default, as in the reference experiments; the paper's text describes a 3-D world (``dim=3``).
* Weights: the paper's text asks for sum w = eta N with eta >= 0.8; the split into a base
  ``floor(0.4 W / C)`` plus a uniformly random composition of the rest, with ``weight_fraction`` = 0.8, is
  the reference's.
* Layout: cargos and destinations on one shuffled circle of 2C + 1 points of radius 1.3 and the workers on a
  central grid of spacing 0.1 are the reference's layout.
"""

from __future__ import annotations

import math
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
from cg_envs.core.hct_obs import HCTObserver, HCTObsIndex
from cg_envs.core.kinematics import clip_unit_norm, integrate, unit

_INF = float("inf")


@dataclass(frozen=True)
class HCTConfig:
    """Constants of HCT. Defaults are the reference values (where the paper differs: the module docstring)."""

    n_workers: int = 50
    """Learning agents N (the paper: n_A = 50)."""
    n_cargos: int = 4
    """Cargos C, each with its own destination."""
    dim: int = 2
    """World dimension: 2 (reference experiments, default) or 3 (the paper's text)."""
    max_cycles: int = 150
    """Episode length; reaching it with a cargo undelivered fails the task."""
    weight_fraction: float = 0.8
    """Total cargo weight is W = int(weight_fraction * n_workers), in (0, 1] (the paper: eta >= 0.8)."""
    dt: float = 0.1
    """Integration time step."""
    damping: float = 0.25
    """Fraction of a free worker's velocity lost per step."""
    mass: float = 15.0
    """Mass of a worker (terminal speed (20 / 15) * 0.1 / 0.25 = 0.533)."""
    force_gain: float = 20.0
    """Force of a unit action."""
    max_speed: float = 3.75
    """Speed cap of a free worker on the full norm (never binds with the defaults)."""
    layout_radius: float = 1.3
    """Cargos and destinations sit on 2C + 1 evenly spaced points of a circle of this radius."""
    grid_spacing: float = 0.1
    """Spacing of the workers' start grid, centred on the origin."""
    attach_radius: float = 0.07
    """A free worker within this distance (inclusive) of a cargo with seats left attaches to it."""
    cargo_speed: float = 0.05
    """Distance a full cargo moves per step."""
    deliver_radius: float = 0.07
    """A cargo within this distance (inclusive) of its destination is delivered."""
    start_reward: float = 0.1
    """Team reward when a cargo first moves."""
    deliver_reward: float = 0.1
    """Team reward when a cargo is delivered."""
    success_reward: float = 1.0
    """Team reward when every cargo is delivered (the episode ends with success)."""

    def __post_init__(self) -> None:
        for name in ("n_workers", "n_cargos", "max_cycles"):
            check_positive_int(name, getattr(self, name))
        if isinstance(self.dim, bool) or not isinstance(self.dim, (int, np.integer)) or self.dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {self.dim!r}")
        check_range("weight_fraction", self.weight_fraction, 0.0, 1.0, low_open=True)
        check_range("damping", self.damping, 0.0, 1.0)
        for name in ("dt", "mass", "max_speed", "layout_radius", "grid_spacing", "attach_radius",
                     "cargo_speed", "deliver_radius"):
            check_range(name, getattr(self, name), 0.0, 1e6, low_open=True)
        check_range("force_gain", self.force_gain, 0.0, 1e6)
        for name in ("start_reward", "deliver_reward", "success_reward"):
            check_range(name, getattr(self, name), -1e6, 1e6)
        if self.base_weight < 1:
            raise ValueError(
                f"weight_fraction * n_workers is too small for n_cargos={self.n_cargos}: the total weight "
                f"W = int({self.weight_fraction} * {self.n_workers}) = {self.total_weight} must give every "
                f"cargo a base weight floor(0.4 W / n_cargos) >= 1, i.e. W >= 2.5 * n_cargos"
            )

    @classmethod
    def from_kwargs(cls, **kwargs) -> HCTConfig:
        """Build a config, rejecting unknown keywords with the list of allowed ones."""
        validate_config_kwargs(cls, kwargs)
        return cls(**kwargs)

    @property
    def total_weight(self) -> int:
        """W = int(weight_fraction * n_workers): the cargo weights sum to this (40 for the defaults)."""
        return int(self.weight_fraction * self.n_workers)

    @property
    def base_weight(self) -> int:
        """Every cargo's minimum weight floor(0.4 W / C), computed exactly as 2W // 5C (4 by default)."""
        return (2 * self.total_weight) // (5 * self.n_cargos)

    @property
    def obs_dim(self) -> int:
        """Length of one worker's observation (237 for the defaults)."""
        N, C, d = self.n_workers, self.n_cargos, self.dim
        return 2 * d + C + 1 + C * (d + 4) + C * d + (N - 1) * (d + 2)

    @property
    def state_dim(self) -> int:
        """Length of the flattened global state (491 for the defaults)."""
        N, C, d = self.n_workers, self.n_cargos, self.dim
        return 1 + N * (2 * d + C + 1) + C * (2 * d + 4) + C * d


def layout_points(n_cargos: int, radius: float, dim: int) -> np.ndarray:
    """The ``2C + 1`` unshuffled layout points, at angles ``2 pi k / (2C + 1)``, shape ``(2C + 1, dim)``."""
    k = 2 * n_cargos + 1
    ang = 2.0 * np.pi * np.arange(k) / k
    pts = np.zeros((k, dim))
    pts[:, 0], pts[:, 1] = radius * np.cos(ang), radius * np.sin(ang)
    return pts


def worker_grid(n_workers: int, spacing: float, dim: int) -> np.ndarray:
    """Start positions, grid point ``i`` for worker ``i``, box centred on the origin, shape ``(N, dim)``."""
    i = np.arange(n_workers)
    if dim == 2:
        side = math.isqrt(n_workers - 1) + 1  # ceil(sqrt(N)), exact in integers
        cells = np.stack([i % side, i // side], axis=1)
    else:
        side = 1
        while side**3 < n_workers:  # ceil(cbrt(N)), exact in integers
            side += 1
        cells = np.stack([i % side, (i // side) % side, i // side**2], axis=1)
    pts = cells * float(spacing)
    return pts - (pts.min(0) + pts.max(0)) / 2.0


def random_composition(total: int, parts: int, rng: np.random.Generator) -> np.ndarray:
    """A uniformly random weak composition of ``total`` into ``parts`` non-negative integers (stars and bars).

    Returns:
        Shape ``(parts,)`` int64, summing to ``total``.
    """
    bars = np.sort(rng.choice(total + parts - 1, size=parts - 1, replace=False))
    edges = np.concatenate([[-1], bars, [total + parts - 1]])
    return (np.diff(edges) - 1).astype(np.int64)


class HCTSim(BatchedSim):
    """``B`` HCT episodes stepped together (rules and layouts in the module docstring).

    Attributes:
        worker_pos: worker positions, shape ``(B, N, d)`` float64.
        worker_vel: worker velocities, shape ``(B, N, d)`` float64.
        attached_to: cargo each worker holds, ``-1`` while free, shape ``(B, N)`` int64. A destroyed worker
            keeps the index of the cargo it delivered.
        cargo_pos: cargo positions, shape ``(B, C, d)`` float64.
        cargo_vel: cargo displacement of the last step / dt (zero if it did not move), shape ``(B, C, d)``.
        cargo_weight: workers needed to move each cargo, shape ``(B, C)`` int64.
        cargo_count: workers attached to each cargo, shape ``(B, C)`` int64.
        cargo_started: cargo has made its first move (start reward paid), shape ``(B, C)`` bool.
        cargo_delivered: shape ``(B, C)`` bool.
        dest_pos: destination ``c`` belongs to cargo ``c``, shape ``(B, C, d)`` float64.
        alive: from the base class; False once a worker is destroyed, shape ``(B, N)`` bool.
        obs_offsets: start column of each observation block (``"own_pos"``, ``"own_vel"``, ``"attached"``,
            ``"time"``, ``"cargos"``, ``"destinations"``, ``"others"``).

    The properties below (``agent_pos`` ... ``lost``) are derived from these arrays on each access, by the
    same rules ``step`` applies: consumers (controllers, targets, renderers) read them instead of
    re-deriving the rules. ``observations`` and ``state`` are built by :class:`cg_envs.core.hct_obs.HCTObserver`
    (its docstring gives the scratch memory per slot).
    """

    slot_arrays = (*BatchedSim.slot_arrays, "worker_pos", "worker_vel", "attached_to", "cargo_pos", "cargo_vel",
                   "cargo_weight", "cargo_count", "cargo_started", "cargo_delivered", "dest_pos")

    def __init__(self, config: HCTConfig | None = None, n_envs: int = 1) -> None:
        self.config = cfg = coerce_config(config, HCTConfig)  # a dict of fields is accepted too
        self.n_agents = N = cfg.n_workers
        self.act_dim = d = cfg.dim
        self.obs_dim = cfg.obs_dim
        self.state_dim = cfg.state_dim
        self.max_cycles = cfg.max_cycles
        super().__init__(n_envs)
        B, C = self.n_envs, cfg.n_cargos
        self.worker_pos = np.zeros((B, N, d))
        self.worker_vel = np.zeros((B, N, d))
        self.attached_to = np.full((B, N), -1, dtype=np.int64)
        self.cargo_pos = np.zeros((B, C, d))
        self.cargo_vel = np.zeros((B, C, d))
        self.cargo_weight = np.full((B, C), cfg.base_weight, dtype=np.int64)
        self.cargo_count = np.zeros((B, C), dtype=np.int64)
        self.cargo_started = np.zeros((B, C), dtype=bool)
        self.cargo_delivered = np.zeros((B, C), dtype=bool)
        self.dest_pos = np.zeros((B, C, d))
        self._points = layout_points(C, cfg.layout_radius, d)
        self._grid = worker_grid(N, cfg.grid_spacing, d)
        self._cargo_ids = np.arange(C)
        self._zero_row = np.zeros((), dtype=np.dtype((np.void, 8 * d)))  # one d-vector of float64 zeros
        self._obs_index = HCTObsIndex(cfg)  # constant tables, shared with subsets
        self.obs_offsets = self._obs_index.offsets
        self._bind_buffers()

    def _bind_buffers(self) -> None:
        """(Re)create the per-slot offsets and the observation scratch buffers, sized by ``n_envs``."""
        B, C = self.n_envs, self.config.n_cargos
        self._bin_base = np.arange(B)[:, None] * (C + 1)  # per-slot offset of the cargo-sum bins
        self._cargo_base = np.arange(B)[:, None] * C  # per-slot offset into (B * C) cargo rows
        self._observer = HCTObserver(self._obs_index, self.config, B)

    def _rows(self, a: np.ndarray) -> np.ndarray:
        """View a C-contiguous float64 ``(..., d)`` array as ``(...)`` records of ``d`` floats (no copy).

        ``_step`` copies whole d-vectors under a per-worker mask; on records that is one long loop instead of
        a strided loop of ``d`` elements per worker.
        """
        return a.view(self._zero_row.dtype)[..., 0]

    # ----------------------------------------------------------------------------------------- derived views
    @property
    def agent_pos(self) -> np.ndarray:
        """Positions of the agents a controller moves (the workers; ``worker_pos``), shape ``(B, N, d)``.

        The same name on every core (AII: the hunters), for code that serves both envs. A view, not a copy.
        """
        return self.worker_pos

    @property
    def agent_vel(self) -> np.ndarray:
        """Velocities of the agents a controller moves (``worker_vel``), shape ``(B, N, d)``; a view."""
        return self.worker_vel

    @property
    def attached(self) -> np.ndarray:
        """Worker holds a cargo (``attached_to >= 0``), shape ``(B, N)`` bool.

        Destroyed workers count: they stay attached to the cargo they delivered. ``carrying`` excludes them.
        """
        return self.attached_to >= 0

    @property
    def carrying(self) -> np.ndarray:
        """Worker is alive and attached to a cargo (it moves with it), shape ``(B, N)`` bool."""
        return self.alive & (self.attached_to >= 0)

    @property
    def free(self) -> np.ndarray:
        """Worker is alive and holds no cargo, shape ``(B, N)`` bool."""
        return self.alive & (self.attached_to < 0)

    @property
    def attached_onehot(self) -> np.ndarray:
        """One-hot of the cargo each worker is attached to (all False while free), shape ``(B, N, C)`` bool.

        Like ``attached``, a destroyed worker keeps its delivered cargo's entry.
        """
        return self.attached_to[..., None] == self._cargo_ids

    @property
    def moving(self) -> np.ndarray:
        """Cargo is full and not delivered, so it moves next step, shape ``(B, C)`` bool."""
        return (self.cargo_count == self.cargo_weight) & ~self.cargo_delivered

    @property
    def seats_left(self) -> np.ndarray:
        """Workers a cargo still needs before it moves, ``cargo_weight - cargo_count``, shape ``(B, C)`` int64."""
        return self.cargo_weight - self.cargo_count

    @property
    def cargo_features(self) -> np.ndarray:
        """Per cargo: weight / N, seats still needed / N, moving, delivered; shape ``(B, C, 4)`` float64.

        The four cargo numbers of the observation and the state (and of the CG targets).
        """
        n = self.config.n_workers
        return np.stack([self.cargo_weight / n, self.seats_left / n, self.moving, self.cargo_delivered], axis=-1)

    @property
    def cargo_to_dest(self) -> np.ndarray:
        """Vector from each cargo to its own destination, ``dest_pos - cargo_pos``, shape ``(B, C, d)`` float64."""
        return self.dest_pos - self.cargo_pos

    @property
    def cargo_dest_dist(self) -> np.ndarray:
        """Distance from each cargo to its destination (delivered once <= ``deliver_radius``), shape ``(B, C)``."""
        return np.linalg.norm(self.cargo_to_dest, axis=-1)

    @property
    def won(self) -> np.ndarray:
        """Every cargo is delivered (the step's success rule), shape ``(B,)`` bool."""
        return np.all(self.cargo_delivered, axis=1)

    @property
    def lost(self) -> np.ndarray:
        """Step ``max_cycles`` is reached with a cargo undelivered (the episode failed), shape ``(B,)`` bool."""
        return ~self.won & (self.t >= self.config.max_cycles)

    # ----------------------------------------------------------------------------------------- reset
    def _reset_slot(self, b: int, rng: np.random.Generator) -> None:
        cfg = self.config
        C = cfg.n_cargos
        # The draw order is part of the env's definition (seeded episodes must not change between versions).
        order = rng.permutation(2 * C + 1)
        self.cargo_pos[b] = self._points[order[:C]]
        self.dest_pos[b] = self._points[order[C : 2 * C]]
        base = cfg.base_weight
        self.cargo_weight[b] = base + random_composition(cfg.total_weight - C * base, C, rng)
        self.cargo_vel[b] = 0.0
        self.cargo_count[b] = 0
        self.cargo_started[b] = False
        self.cargo_delivered[b] = False
        self.worker_pos[b] = self._grid
        self.worker_vel[b] = 0.0
        self.attached_to[b] = -1

    # ----------------------------------------------------------------------------------------- step
    def _step(self, actions: np.ndarray) -> StepResult:
        cfg = self.config
        B, C, d = self.n_envs, cfg.n_cargos, cfg.dim
        u = clip_unit_norm(actions)
        reward = np.zeros(B)
        attached = self.attached_to >= 0
        slot_cargo = np.maximum(self.attached_to, 0) + self._cargo_base  # (B, N) row of the worker's cargo

        # 1. cargos full at the end of the last step move along their workers' unit mean direction
        moving = self.moving
        any_moving = moving.any()
        if any_moving:
            bins = (np.where(attached, self.attached_to, C) + self._bin_base).ravel()  # bin C: free workers
            total = np.empty((B, C, d))
            for k in range(d):  # a loop over coordinates; bincount sums every slot's cargos at once
                sums = np.bincount(bins, weights=u[:, :, k].ravel(), minlength=B * (C + 1))
                total[:, :, k] = sums.reshape(B, C + 1)[:, :C]
            mean = total / np.maximum(self.cargo_count, 1)[..., None]
            disp = unit(mean) * (cfg.cargo_speed * moving)[..., None]
            self.cargo_pos += disp
            np.divide(disp, cfg.dt, out=self.cargo_vel)
            reward += cfg.start_reward * (moving & ~self.cargo_started).sum(1)
            self.cargo_started |= moving
        else:
            self.cargo_vel[...] = 0.0

        # 2. free live workers integrate (others get zero force: destroyed workers have zero velocity and
        #    stay put; carriers of a resting cargo rest on it); then carriers are put back onto their cargo.
        #    ``_rows`` views each d-vector as one record, so masked row copies run as one long loop.
        free = self.alive & ~attached
        force = u * cfg.force_gain
        if not free.all():
            np.copyto(self._rows(force), self._zero_row, where=~free)
        integrate(self.worker_pos, self.worker_vel, force, mass=cfg.mass, dt=cfg.dt, damping=cfg.damping,
                  max_speed=cfg.max_speed)
        if any_moving:
            carried = attached & self.alive
            cargo_rows = self._rows(self.cargo_pos).reshape(B * C)
            np.copyto(self._rows(self.worker_pos), np.take(cargo_rows, slot_cargo, axis=0, mode="clip"), where=carried)
            cargo_rows = self._rows(self.cargo_vel).reshape(B * C)
            np.copyto(self._rows(self.worker_vel), np.take(cargo_rows, slot_cargo, axis=0, mode="clip"), where=carried)

        # 3. free workers in reach attach to the nearest open cargo; lowest agent index wins the seats
        seats = self.seats_left
        open_cargo = ~self.cargo_delivered & (seats > 0)
        if free.any() and open_cargo.any():
            # cargo-major (B, C, N) so that the inner loops run over workers; a loop over coordinates
            d2 = np.square(self.worker_pos[:, None, :, 0] - self.cargo_pos[:, :, None, 0])
            for k in range(1, d):
                d2 += np.square(self.worker_pos[:, None, :, k] - self.cargo_pos[:, :, None, k])
            reach = d2 <= cfg.attach_radius**2
            reach &= open_cargo[:, :, None]
            reach &= free[:, None, :]
            if reach.any():
                d2[~reach] = _INF
                choice = d2.argmin(1)  # (B, N): the nearest open cargo in reach (ties: lowest index)
                pick = (choice[:, None, :] == self._cargo_ids[:, None]) & np.any(reach, axis=1)[:, None, :]
                if (pick.sum(2) > seats).any():  # more takers than seats somewhere: lowest indices first
                    pick &= np.cumsum(pick, axis=2) <= seats[:, :, None]
                jb, jn = np.nonzero(pick.any(1))
                self.attached_to[jb, jn] = choice[jb, jn]
                self.cargo_count += pick.sum(2)
                self.worker_pos[jb, jn] = self.cargo_pos[jb, choice[jb, jn]]
                self.worker_vel[jb, jn] = 0.0

        # 4. deliveries destroy the carriers; all delivered wins, the time limit fails
        gap = self.cargo_pos - self.dest_pos
        arrived = (np.einsum("bcd,bcd->bc", gap, gap) <= cfg.deliver_radius**2) & ~self.cargo_delivered
        if arrived.any():
            reward += cfg.deliver_reward * arrived.sum(1)
            self.cargo_delivered |= arrived
            cargo_row = np.maximum(self.attached_to, 0) + self._cargo_base  # includes this step's joins
            doomed = (self.attached_to >= 0) & arrived.ravel()[cargo_row]
            self.alive &= ~doomed
            self.worker_vel[doomed] = 0.0
        success = self.won
        reward += cfg.success_reward * success
        terminated = success | (self.t >= cfg.max_cycles)
        return StepResult(reward=reward, terminated=terminated, success=success)

    # ----------------------------------------------------------------------------------------- views
    def observations(self, out: np.ndarray | None = None) -> np.ndarray:
        """Egocentric observation of every worker (layout in the module docstring).

        Args:
            out: optional ``(B, N, obs_dim)`` float32 array to write into (saves the allocation).

        Returns:
            Shape ``(B, N, obs_dim)`` float32: ``out``, or a new array.
        """
        return self._observer.observations(self, out)

    def state(self) -> np.ndarray:
        """Global entity table, flattened (layout in the module docstring).

        Returns:
            Shape ``(B, state_dim)`` float32.
        """
        return self._observer.state(self)
