"""Loading a checkpoint into a model built from the run's config, and the RNG states a checkpoint holds.

Nothing is unpickled: weights are read weights-only and SB3's counters come from ``state.json``
(``cg_agent.checkpoint``). On resume the per-slot env generators and torch's generator are put back, and the
model forgets its last observation, so the next ``learn`` starts fresh episodes from the restored generators.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cg_agent.run_dir import RunDirError, load_state


def rng_snapshot(sim) -> dict[str, Any]:
    """The RNG states a checkpoint needs: every env slot's generator and torch's."""
    import torch

    return {"env_rng": [rng.bit_generator.state for rng in sim.rngs], "torch_rng": torch.get_rng_state().tolist()}


def resume_model(model, model_path: Path, sim, state: dict) -> Any:
    """Load a checkpoint into ``model`` (built from the run's config) and put back the RNG states.

    Nothing is unpickled: the weights are read weights-only and SB3's counters come from ``state``
    (``cg_agent.checkpoint``).

    Args:
        model: a fresh model of the run's config, on the training VecEnv.
        model_path: the checkpoint's ``model.zip``.
        sim: the batched core under the model's env, whose per-slot generators are restored.
        state: the checkpoint's state (``env_rng``, ``torch_rng``, ``sb3``).

    Returns:
        The model, with no last observation: the next ``learn`` starts fresh episodes from the restored
        generators (episodes in flight at checkpoint time are discarded).

    Raises:
        RunDirError: unusable weights or RNG states.
    """
    import torch

    load_model(model, model_path, state)
    try:
        rngs = [np.random.Generator(np.random.PCG64()) for _ in range(sim.n_envs)]
        for rng, s in zip(rngs, state["env_rng"], strict=True):
            rng.bit_generator.state = s
        torch_rng = torch.tensor(state["torch_rng"], dtype=torch.uint8)
        torch.set_rng_state(torch_rng)
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise RunDirError(f"checkpoint {model_path.parent} has unusable RNG states: {exc}") from None
    sim.rngs = rngs
    model._last_obs = None
    return model


def load_model(model, model_path: Path, state: dict) -> None:
    """Put a checkpoint's weights (weights-only) and SB3 counters into a model built from the run's config.

    Raises:
        RunDirError: unusable weights (not weights-only, corrupted, or another config's shapes).
    """
    from cg_agent.checkpoint import CheckpointError, load_weights

    try:
        load_weights(model, model_path, state.get("sb3"))
    except CheckpointError as exc:
        raise RunDirError(str(exc)) from None
    if "sb3" not in state:  # a checkpoint from before SB3's counters were saved in state.json
        model.num_timesteps = int(state.get("decisions", 0))
        model._n_updates = int(state.get("update", 0)) * model.n_epochs


def load_checkpoint(run: Path, checkpoint: str, cfg, model) -> dict:
    """Load a run's checkpoint (``checkpoint``: "best" or "latest") into ``model``, built from the run's config.

    Returns:
        The checkpoint's state.

    Raises:
        RunDirError: a missing, corrupted or unsafe checkpoint, or one from another env than the run's.
    """
    model_path, state = load_state(run, checkpoint)
    if state.get("env") != cfg.env:
        raise RunDirError(f"checkpoint {model_path} is from env {state.get('env')!r}, the run says {cfg.env!r}")
    load_model(model, model_path, state)
    return state
