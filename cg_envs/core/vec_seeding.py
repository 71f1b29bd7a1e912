"""Seeding a batched core from the seeds an SB3-style ``VecEnv`` holds for its next ``reset``.

SB3's ``VecEnv.seed(s)`` gives VecEnv slot ``k`` the seed ``s + k``; ``VecEnv`` slots need not be env slots
(one slot per agent puts ``N`` VecEnv slots in each env). The rule both of our VecEnvs follow: after
``seed(s)``, env ``b`` of the core is seeded ``s + b`` (not ``s + b * N``), so it replays the single env reset
with ``seed=s+b``; seeds set slot by slot instead give env ``b`` the seed of its first VecEnv slot.

Nothing here imports SB3 or torch (``cg_envs`` stays free of them).
"""

from __future__ import annotations

from cg_envs.core.batched import BatchedSim


def seed_for_reset(sim: BatchedSim, slot_seeds: list[int | None], slots_per_env: int = 1) -> None:
    """Seed ``sim``'s generators from a VecEnv's pending seeds, before the VecEnv resets the core.

    Args:
        sim: the batched core (``B`` env slots).
        slot_seeds: the VecEnv's seeds, one per VecEnv slot (``B * slots_per_env``); None leaves that env's
            generator as it is.
        slots_per_env: consecutive VecEnv slots that belong to one env (``N`` for one slot per agent).

    Raises:
        ValueError: a seed that is not a non-negative integer or None, or not one seed per VecEnv slot
            (nothing is reseeded then).
    """
    n_slots = sim.n_envs * slots_per_env
    first = slot_seeds[0] if slot_seeds else None
    if first is not None and slot_seeds == [first + k for k in range(n_slots)]:  # (so no seed is None)
        sim.seed(first)  # ``VecEnv.seed(s)`` gave slot k the seed s + k: env b gets s + b
    else:
        sim.seed_slots(slot_seeds[::slots_per_env])  # set by hand: env b takes the seed of its first slot
