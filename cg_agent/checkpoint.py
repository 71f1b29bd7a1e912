"""Load a checkpoint's weights without unpickling anything.

A checkpoint's ``model.zip`` is the file SB3's ``save`` writes (its ``data`` entry holds cloudpickled
objects: spaces, schedules, the policy class). ``BaseAlgorithm.load`` unpickles that entry, so a run
directory someone hands you could run code the moment it is evaluated, rendered or resumed. Here that entry
is never read:

* the model is built fresh from the run's ``config.json`` by the same code that builds it for training;
* only the ``policy.pth`` and ``policy.optimizer.pth`` entries are read, with ``torch.load(...,
  weights_only=True)``, which accepts tensors and plain containers and refuses any other pickled object;
* SB3's counters (``num_timesteps``, ``_n_updates``, the episode-info buffers) come from our own
  ``state.json`` (key ``"sb3"``), written by ``model_counters`` at checkpoint time.
"""

from __future__ import annotations

import io
import pickle
import zipfile
from collections import deque
from pathlib import Path
from typing import Any

WEIGHT_ENTRIES = {"policy": "policy.pth", "policy.optimizer": "policy.optimizer.pth"}
"""SB3 object name -> the ``model.zip`` entry holding its ``state_dict``."""


class CheckpointError(ValueError):
    """A checkpoint's weights cannot be loaded safely (missing, corrupted, foreign or not weights-only)."""


def model_counters(model) -> dict[str, Any]:
    """SB3's training counters of ``model`` as plain JSON values (saved in ``state.json``)."""
    return {
        "num_timesteps": int(model.num_timesteps),
        "n_updates": int(model._n_updates),
        "episode_num": int(model._episode_num),
        "ep_info_buffer": [{k: float(v) for k, v in e.items()} for e in (model.ep_info_buffer or [])],
        "ep_success_buffer": [bool(s) for s in (model.ep_success_buffer or [])],
    }


def read_weights(path: Path) -> dict[str, Any]:
    """The state dicts in a ``model.zip``, loaded weights-only.

    Args:
        path: the checkpoint's ``model.zip``.

    Returns:
        ``{"policy": state_dict, "policy.optimizer": state_dict}``.

    Raises:
        CheckpointError: not a zip, an entry missing, or an entry holding anything but tensors and plain
            containers (a pickled object is refused, never built).
    """
    import torch

    params = {}
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            for obj, entry in WEIGHT_ENTRIES.items():
                if entry not in names:
                    raise CheckpointError(f"checkpoint {path} has no {entry}: not a model saved by cg-agent")
                params[obj] = torch.load(io.BytesIO(archive.read(entry)), map_location="cpu", weights_only=True)
    except zipfile.BadZipFile:
        raise CheckpointError(f"checkpoint {path} is not a zip file (corrupted or truncated)") from None
    except pickle.UnpicklingError as exc:
        # weights_only refused a non-tensor object: report the first line of torch's long explanation
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "unsupported object"
        raise CheckpointError(f"checkpoint {path} holds more than weights, refused: {first}") from None
    except (RuntimeError, EOFError, OSError, ValueError) as exc:
        raise CheckpointError(f"checkpoint {path} cannot be read: {exc}") from None
    return params


def load_weights(model, path: Path, counters: dict[str, Any] | None) -> None:
    """Put a checkpoint's weights and optimiser state into ``model`` (built from the run's config).

    Args:
        model: a freshly built SB3 algorithm of the run's config.
        path: the checkpoint's ``model.zip``.
        counters: ``model_counters`` output from ``state.json``, or None (older checkpoints): then
            ``num_timesteps`` and ``_n_updates`` stay as they are and the caller sets what it knows.

    Raises:
        CheckpointError: unreadable weights, or weights whose shapes do not fit the model (another config).
    """
    params = read_weights(path)
    try:
        model.set_parameters(params, exact_match=True, device="cpu")
    except (RuntimeError, ValueError, KeyError) as exc:
        lines = str(exc).strip().splitlines()
        raise CheckpointError(f"checkpoint {path} does not fit the run's config: {lines[0] if lines else exc}") \
            from None
    if counters is not None:
        model.num_timesteps = int(counters["num_timesteps"])
        model._n_updates = int(counters["n_updates"])
        model._episode_num = int(counters["episode_num"])
        model.ep_info_buffer = deque(counters["ep_info_buffer"], maxlen=model._stats_window_size)
        model.ep_success_buffer = deque(counters["ep_success_buffer"], maxlen=model._stats_window_size)
