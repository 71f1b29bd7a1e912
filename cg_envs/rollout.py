"""Roll out a raw-action policy on a batched core and summarise the episodes (no torch needed).

``evaluate_raw(env, policy, episodes, seed)`` runs episode ``k`` in slot ``k`` of one batch seeded with
``seed`` (so episode ``k`` is the PettingZoo episode ``reset(seed=seed + k)``) and steps until every slot
has finished once. ``record_gif`` replays episode 0 through the PettingZoo view and writes its frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cg_envs import get_entry

EVAL_SEED_BASE = 1_000_000
"""Evaluation episode ``k`` of every method uses seed ``EVAL_SEED_BASE + k`` (training seeds stay far below)."""


def eval_seeds(n: int) -> list[int]:
    """The fixed evaluation seeds shared by every method: ``EVAL_SEED_BASE .. EVAL_SEED_BASE + n - 1``."""
    return list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + n))


@dataclass
class RolloutSummary:
    """Per-episode outcomes of a rollout, shape ``(episodes,)`` each."""

    success: np.ndarray
    """Episode ended with the task solved."""
    returns: np.ndarray
    """Undiscounted team return."""
    lengths: np.ndarray
    """Env steps until the episode ended."""

    def as_dict(self) -> dict[str, float]:
        """Success rate, mean return and mean length as plain floats."""
        return {
            "episodes": int(self.success.size),
            "success_rate": float(self.success.mean()),
            "mean_return": float(self.returns.mean()),
            "mean_length": float(self.lengths.mean()),
        }

    def metrics(self) -> dict[str, float]:
        """The evaluation metrics every training run logs (``eval.csv``, ``progress.csv``, TensorBoard)."""
        return {
            "eval/success_rate": float(self.success.mean()),
            "eval/return": float(self.returns.mean()),
            "eval/ep_length": float(self.lengths.mean()),
        }


def first_episodes(step, env_time, reset_slots, episodes: int) -> RolloutSummary:
    """Step a batch until every slot has finished one episode; later episodes are stepped but ignored.

    Args:
        step: ``step() -> (reward, ended, success)``, each ``(B,)``: one step of the whole batch.
        env_time: ``env_time() -> (B,)`` env steps of each slot's current episode.
        reset_slots: ``reset_slots(indices)`` starts new episodes in finished slots (the batch stays whole).
        episodes: ``B``.

    Returns:
        The outcome of each slot's first episode.
    """
    returns = np.zeros(episodes)
    lengths = np.zeros(episodes, dtype=np.int64)
    success = np.zeros(episodes, dtype=bool)
    finished = np.zeros(episodes, dtype=bool)
    while not finished.all():
        reward, ended, solved = step()
        live = ~finished
        returns += np.where(live, reward, 0.0)
        newly = ended & live
        lengths[newly] = env_time()[newly]
        success |= newly & solved
        finished |= ended
        if ended.any():
            reset_slots(np.flatnonzero(ended))
    return RolloutSummary(success=success, returns=returns, lengths=lengths)


def evaluate_raw(env: str, policy, episodes: int, seed: int = 0, **env_kwargs) -> RolloutSummary:
    """Run ``episodes`` seeded episodes of ``policy`` on the batched core of ``env``.

    Args:
        env: registry name, ``"aii"`` or ``"hct"``.
        policy: object with ``act(sim) -> (B, N, act_dim)`` actions.
        episodes: number of episodes (one slot each).
        seed: episode ``k`` uses seed ``seed + k``.
        **env_kwargs: config fields of the env.

    Returns:
        The per-episode outcomes.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    entry = get_entry(env)
    sim = entry.load_sim_cls()(entry.load_config_cls().from_kwargs(**env_kwargs), n_envs=episodes)
    sim.reset(seed=seed)

    def step():
        result = sim.step(policy.act(sim))
        return result.reward, result.terminated, result.success

    return first_episodes(step, lambda: sim.t, sim.reset_slots, episodes)


def record_gif(env: str, policy, path: str, seed: int = 0, fps: int = 10, **env_kwargs) -> int:
    """Play one episode (``reset(seed=seed)``) through the PettingZoo view and write it as a GIF.

    Returns:
        The number of frames written.
    """
    try:
        import imageio.v2 as imageio
    except ImportError as exc:  # pragma: no cover - imageio is a dependency, but say how to fix it
        raise ImportError("writing a GIF needs imageio: pip install imageio") from exc
    par = get_entry(env).load_module().parallel_env(render_mode="rgb_array", **env_kwargs)
    par.reset(seed=seed)
    frames = [par.render()]
    while par.agents:
        actions = policy.act(par.sim)[0]
        par.step({a: actions[par.agent_name_mapping[a]] for a in par.agents})
        frames.append(par.render())
    imageio.mimsave(path, frames, duration=1000 / fps, loop=0)
    par.close()
    return len(frames)
