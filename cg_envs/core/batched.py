"""The contract every batched simulation core follows, and the per-slot seeding they share.

A core holds ``B`` independent env slots as batch-first arrays. All randomness is drawn at reset, per slot,
from that slot's own ``numpy.random.Generator``. Seeding with ``seed=s`` gives slot ``b`` the generator of
``gymnasium.utils.seeding.np_random(s + b)`` (SB3's ``VecEnv.seed`` convention), which is also what a
PettingZoo env gets from ``reset(seed=s + b)``; so slot ``b`` of a batch replays exactly the episodes of a
single env reset with ``seed=s+b``, auto-resets included (the generator simply continues).

Resets loop over the slots being reset, because each slot owns its generator; that happens once per episode,
never per step. ``step`` is fully vectorised.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Protocol, Self, TypeVar

import numpy as np
from gymnasium.utils import seeding

from cg_envs.core.checks import check_int, check_real, check_seed


@dataclass
class StepResult:
    """What one batched step returns. Every array is indexed by env slot first."""

    reward: np.ndarray
    """Team reward of this step, shape ``(B,)`` float64 (every agent of a slot gets the same reward)."""
    terminated: np.ndarray
    """Episode ended this step, shape ``(B,)`` bool. Both benchmarks end only by task rules, never truncate."""
    success: np.ndarray
    """Episode ended this step with the task solved, shape ``(B,)`` bool (False where not terminated)."""


def validate_config_kwargs(cls: type, kwargs: dict) -> None:
    """Fail on an unknown keyword instead of ignoring it (a typo must not silently use a default).

    Args:
        cls: the config dataclass.
        kwargs: the keywords the user passed.

    Raises:
        ValueError: naming the unknown keys and listing the allowed ones.
    """
    allowed = {f.name for f in fields(cls)}
    unknown = sorted(set(kwargs) - allowed)
    if unknown:
        raise ValueError(f"unknown argument(s) {unknown} for {cls.__name__}; allowed: {sorted(allowed)}")


def check_positive_int(name: str, value: object) -> None:
    """Raise ``ValueError`` unless ``value`` is an int >= 1 (``checks.check_int`` with ``low=1``)."""
    check_int(name, value, 1)


def check_range(name: str, value: object, low: float, high: float, *, low_open: bool = False) -> None:
    """Raise ``ValueError`` unless ``low <= value <= high`` (``low < value`` if ``low_open``) and finite."""
    check_real(name, value, low, high, low_open=low_open)


ACTION_KINDS = "fiu"
"""numpy dtype kinds an action may have: float, signed or unsigned int. Not bool (a flag is not a force),
complex, string or object. The core and the PettingZoo views apply this one rule."""


def action_fault(value: Any, act_dim: int) -> str | None:
    """What is wrong with one agent's action, as the end of a sentence, or None if it is valid.

    Args:
        value: the action (anything array-like).
        act_dim: the action dimension.
    """
    try:
        value = np.asarray(value)
    except (ValueError, TypeError) as exc:
        return f"is not an array of numbers: {exc}"
    if value.dtype.kind not in ACTION_KINDS:
        return f"must be real numbers (float or int dtype), got dtype {value.dtype}"
    if value.shape != (act_dim,):
        return f"must have shape ({act_dim},), got {value.shape}"
    if not np.isfinite(value).all():
        return f"must be finite, got {value}"
    return None


class KwargsConfig(Protocol):
    """A core's config dataclass: ``from_kwargs(**fields)`` builds and validates one (unknown fields raise)."""

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> Self: ...


ConfigT = TypeVar("ConfigT", bound=KwargsConfig)


def coerce_config(config: Any, cls: type[ConfigT]) -> ConfigT:
    """A core's config: ``None`` gives the defaults, a dict its keyword arguments, an instance itself.

    Raises:
        ValueError: unknown or invalid fields (from ``cls.from_kwargs``), or any other type.
    """
    if config is None:
        return cls()
    if isinstance(config, cls):
        return config
    if isinstance(config, dict):
        return cls.from_kwargs(**config)
    raise ValueError(f"config must be {cls.__name__}, a dict of its fields or None, got {type(config).__name__}")


def physical_memory() -> int | None:
    """Bytes of physical memory of this machine, or None where the OS does not say."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


class BatchedSimClass(Protocol):
    """A batched core's class: ``cls(config, n_envs)``, ``config`` its config, a dict of its fields or None."""

    def __call__(self, config: Any = None, n_envs: int = 1) -> BatchedSim: ...


class BatchedSim:
    """Base class of the batched cores: slots, generators, time, and the step preconditions.

    Subclasses set ``n_agents``, ``act_dim``, ``obs_dim``, ``state_dim`` and ``max_cycles``, and implement
    ``_reset_slot``, ``_step`` and ``observations`` / ``state``.

    Attributes:
        n_envs: number of slots ``B``.
        t: steps taken in the current episode of each slot, shape ``(B,)`` int64.
        done: slot's episode has ended and it must be reset before stepping, shape ``(B,)`` bool.
        alive: agent still in the episode, shape ``(B, N)`` bool (HCT destroys delivered workers).
        rngs: one generator per slot.
    """

    n_agents: int
    act_dim: int
    obs_dim: int
    state_dim: int
    max_cycles: int
    slot_arrays: ClassVar[tuple[str, ...]] = ("t", "done", "alive")
    """Names of every per-slot state array (leading axis B); subclasses extend it."""

    def __init__(self, n_envs: int) -> None:
        check_positive_int("n_envs", n_envs)
        self._check_memory(int(n_envs))
        self.n_envs = int(n_envs)
        self.t = np.zeros(self.n_envs, dtype=np.int64)
        self.done = np.ones(self.n_envs, dtype=bool)
        self.alive = np.ones((self.n_envs, self.n_agents), dtype=bool)
        self.rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(self.n_envs)]
        self._has_reset = False

    def slot_nbytes(self) -> int:
        """A lower bound on the bytes one slot needs: its observation, state and scratch buffers (float32)."""
        return 4 * (4 * self.n_agents * self.obs_dim + 2 * self.state_dim) + 1024  # + generator and small arrays

    def _check_memory(self, n_envs: int) -> None:
        """Refuse, before allocating anything, a slot count whose buffers cannot fit in this machine's memory
        (otherwise creating the per-slot generators alone runs for minutes before the allocation fails)."""
        need, have = n_envs * self.slot_nbytes(), physical_memory()
        if have is not None and need > have:
            raise ValueError(f"n_envs={n_envs} needs at least {need / 2**30:.1f} GiB for the simulation's buffers; "
                             f"this machine has {have / 2**30:.1f} GiB")

    # ----------------------------------------------------------------------------------------- seeding
    def seed(self, seed: int | None) -> None:
        """Re-create every slot's generator: slot ``b`` from ``seed + b`` (fresh entropy if ``None``)."""
        check_seed(seed)
        self.rngs = [seeding.np_random(None if seed is None else int(seed) + b)[0] for b in range(self.n_envs)]

    def seed_slots(self, seeds: list[int | None]) -> None:
        """Re-create each slot's generator from its own seed (``None`` keeps that slot's generator).

        Every seed is checked before any generator changes.
        """
        if len(seeds) != self.n_envs:
            raise ValueError(f"need one seed per slot ({self.n_envs}), got {len(seeds)}")
        for seed in seeds:
            check_seed(seed)
        for b, seed in enumerate(seeds):
            if seed is not None:
                self.rngs[b] = seeding.np_random(int(seed))[0]

    # ----------------------------------------------------------------------------------------- reset
    def reset(self, seed: int | None = None) -> None:
        """Reset every slot; with ``seed`` given, reseed first (slot ``b`` from ``seed + b``)."""
        if seed is not None:
            self.seed(seed)
        self.reset_slots(np.arange(self.n_envs))

    def reset_slots(self, slots: np.ndarray) -> None:
        """Start a new episode in the given slots, drawing from their own generators.

        Args:
            slots: distinct slot indices in ``[0, B)``, shape ``(S,)`` int (or a boolean mask of shape ``(B,)``).

        Raises:
            ValueError: a mask of another length, indices out of range, repeated or not integers; nothing is
                reset then.
        """
        slots = self._check_slots(slots)
        for b in slots.tolist():  # one generator per slot; once per episode, not per step
            self._reset_slot(b, self.rngs[b])
        self.t[slots] = 0
        self.done[slots] = False
        self.alive[slots] = True
        self._has_reset = True

    def _check_slots(self, slots: Any) -> np.ndarray:
        """``slots`` as distinct int64 indices, validated before anything acts on them."""
        slots = np.asarray(slots)
        if slots.dtype == bool:
            if slots.shape != (self.n_envs,):
                raise ValueError(f"a boolean slot mask must have shape ({self.n_envs},), got {slots.shape}")
            return np.flatnonzero(slots)
        if slots.size == 0:
            return np.zeros(0, dtype=np.int64)
        if slots.ndim != 1 or slots.dtype.kind not in "iu":
            raise ValueError(f"slots must be a 1-D array of integer indices or a boolean mask, got {slots.dtype} "
                             f"{slots.shape}")
        if slots.min() < 0 or slots.max() >= self.n_envs:
            raise ValueError(f"slot indices must be in [0, {self.n_envs}), got {slots.tolist()[:10]}")
        if np.unique(slots).size != slots.size:  # a repeat would draw twice from that slot's generator
            raise ValueError(f"slot indices must be distinct, got {slots.tolist()[:10]}")
        return slots.astype(np.int64, copy=False)

    def _reset_slot(self, b: int, rng: np.random.Generator) -> None:
        raise NotImplementedError

    # ----------------------------------------------------------------------------------------- subsets
    def subset(self, slots: np.ndarray) -> BatchedSim:
        """A sim over copies of the given slots' state, sharing this sim's generators and constant tables.

        Used to step only some slots (e.g. the Cooperation Graph env, where slots in their head start take
        no env steps) at the cost of the active slots only; ``write_back`` stores the result.

        Args:
            slots: slot indices, shape ``(S,)`` int.
        """
        slots = np.asarray(slots, dtype=np.int64)
        sub = object.__new__(type(self))
        sub.__dict__.update(self.__dict__)
        sub.n_envs = int(slots.size)
        for name in self.slot_arrays:
            setattr(sub, name, getattr(self, name)[slots])
        sub.rngs = [self.rngs[b] for b in slots.tolist()]
        sub._bind_buffers()
        return sub

    def write_back(self, sub: BatchedSim, slots: np.ndarray) -> None:
        """Store the state of ``sub`` (made by ``subset(slots)``) back into the given slots."""
        for name in self.slot_arrays:
            getattr(self, name)[slots] = getattr(sub, name)

    def _bind_buffers(self) -> None:
        """(Re)create views into the state arrays and scratch buffers sized by ``n_envs``."""

    # ----------------------------------------------------------------------------------------- step
    def step(self, actions: np.ndarray) -> StepResult:
        """Advance every slot one step.

        Args:
            actions: per-agent actions, shape ``(B, N, act_dim)``, real-valued and finite. Vectors with norm
                above 1 are scaled to unit norm. Rows of destroyed agents are ignored.

        Returns:
            The step's rewards, terminations and success flags.

        Raises:
            RuntimeError: before the first reset, or if a slot whose episode ended was not reset.
            ValueError: on a wrong shape, a non-real dtype or a non-finite entry (nothing is changed).
        """
        if not self._has_reset:
            raise RuntimeError("step() called before reset(); call reset() first")
        if self.done.any():
            bad = np.flatnonzero(self.done).tolist()
            raise RuntimeError(f"slots {bad[:10]} have ended their episode; call reset_slots() on them first")
        actions = np.asarray(actions)
        expected = (self.n_envs, self.n_agents, self.act_dim)
        if actions.shape != expected:
            raise ValueError(f"actions must have shape {expected} (B, N, act_dim), got {actions.shape}")
        if actions.dtype.kind not in ACTION_KINDS:
            raise ValueError(f"actions must be real numbers (float or int dtype), got dtype {actions.dtype}")
        finite = np.isfinite(actions)
        if not finite.all():
            b, i = np.argwhere(~finite.all(-1))[0]
            raise ValueError(f"non-finite action (NaN or inf) for slot {b}, agent {i}: {actions[b, i]}")
        self.t += 1  # _step sees the step count including this step (time limit: t == max_cycles)
        result = self._step(actions)
        self.done |= result.terminated
        return result

    def _step(self, actions: np.ndarray) -> StepResult:
        raise NotImplementedError

    # ----------------------------------------------------------------------------------------- views
    def observations(self, out: np.ndarray | None = None) -> np.ndarray:
        """Per-agent egocentric observations, shape ``(B, N, obs_dim)`` float32: a new array each call, or
        written into ``out`` when given (a reused buffer: copy what you keep)."""
        raise NotImplementedError

    def state(self) -> np.ndarray:
        """The global entity table, flattened, shape ``(B, state_dim)`` float32."""
        raise NotImplementedError
