"""Known-good and floor controllers that act on the raw per-agent actions of the batched cores.

Every policy has ``act(sim) -> actions`` of shape ``(B, N, act_dim)`` and keeps any per-episode plan per
slot, re-planning a slot when its step counter is 0 (a fresh episode), so it works under auto-reset.
"""

from cg_envs.policies.random_policy import RandomPolicy
from cg_envs.policies.scripted_aii import ScriptedAII
from cg_envs.policies.scripted_hct import ScriptedHCT

__all__ = ["RandomPolicy", "ScriptedAII", "ScriptedHCT", "make_policy"]


def make_policy(env: str, name: str, seed: int | None = None):
    """Build a policy by name: ``"scripted"`` (the env's registered scripted policy) or ``"random"``.

    Raises:
        ValueError: an unknown env or policy name, or an env without a scripted policy.
    """
    from cg_envs import get_entry

    entry = get_entry(env)
    if name == "random":
        return RandomPolicy(seed=seed)
    if name == "scripted":
        return entry.load_scripted()()
    raise ValueError(f"unknown policy {name!r}; known: ['random', 'scripted']")
