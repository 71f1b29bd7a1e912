"""HCT: Hazardous Cargo Transport (version 0).

Workers must split into groups sized to the cargo weights, lift each cargo (it moves only once exactly
``weight`` workers hold it) and carry it to its own destination, where the cargo and its carriers are
destroyed. Rewards are sparse: +0.1 when a cargo starts moving, +0.1 when it is delivered, +1 when all are.

| | |
|---|---|
| Import | ``from cg_envs import hct_v0`` |
| Agents | ``worker_0`` .. ``worker_{N-1}`` (N = ``n_workers`` = 50); delivered workers leave ``agents`` |
| Action space | ``Box(-1, 1, (dim,), float32)`` per worker (``dim=2``); norm > 1 is scaled to 1 |
| Observation space | ``Box(-inf, inf, (obs_dim,), float32)``, obs_dim = 2d + C + 1 + C(d+4) + Cd + (N-1)(d+2) = 237 |
| State space | ``Box(-inf, inf, (state_dim,), float32)``, the global entity table (see ``HCTSim.state``) |
| Parallel API | yes (native); AEC through PettingZoo's ``parallel_to_aec``, each action checked as it is given |
| Actions of workers that have left | accepted and ignored (see below); a name outside ``possible_agents`` raises |

### Where we follow the reference code over the paper's text
* Planar (``dim=2``) by default as in the reference experiments; the paper's text says 3-D (``dim=3``).
* Layout: ``2C + 1`` points evenly spaced on a circle of radius 1.3, shuffled each episode; cargos take
  ``C`` of them, destinations another ``C`` (cargo i -> destination i), one is unused.
* Weights: integers summing to ``W = int(0.8 N)`` (the paper: sum w = eta N, eta >= 0.8); each cargo gets
  ``floor(0.4 W / C)`` and the rest is split by a uniformly random composition (weights 4..28 by default).

### Dynamics, in the order of a step
1. A cargo that was full (``weight`` workers attached) at the end of the previous step moves ``0.05`` along
   the unit mean of its attached workers' commanded directions (so a cargo goes the wrong way if its workers
   pull the wrong way); attached workers move with it. Its first move pays +0.1.
2. Free workers integrate (as AII, mass 15: terminal speed 0.533; speed cap 3.75).
3. A free worker within ``0.07`` (inclusive) of an undelivered cargo with seats left attaches (snapped on,
   never detaches); when more reach a cargo than it has seats, the lowest agent index wins.
4. A cargo within ``0.07`` of its destination is delivered: +0.1, and its attached workers are destroyed
   (``terminated`` and removed from ``env.agents``, the PettingZoo meaning of death).
So a cargo filled at step t first moves at t + 1, and its +0.1 is paid on that first move.

### Observation of worker i
Own position (d), own velocity (d), one-hot of the cargo it is attached to (C, all zero if free), time
fraction; for every cargo: relative position (d), weight / N, still-needed / N, moving flag, delivered
flag; for every destination: relative position (d); for every other worker in index order: relative
position (d), attached flag, alive flag (a destroyed worker reads all zeros, so it never looks like a
free worker at your own position). The exact offsets are in :mod:`cg_envs.core.hct_sim`.

### Episode end (``terminated`` for every live worker; never truncated)
* Success: every cargo delivered: +1 (the maximum return is ``0.2 C + 1 = 1.8``).
* Failure: ``max_cycles=150`` steps with a cargo undelivered (the cargo leaks).
* The last step's infos hold ``is_success``.
* Workers leave one cargo at a time, so the episode does not end when the first agent is done: a wrapper
  must end it when ``agents`` is empty (TorchRL: ``done_on_any=False``), or the +1 is never reached.

### Actions of workers that have left
``step`` needs an action for every worker in ``agents``. An action for a worker that was destroyed earlier
(in ``possible_agents`` but not in ``agents``) is accepted and ignored, whatever its value: wrappers that
keep a fixed agent set (TorchRL's ``PettingZooWrapper`` with ``use_mask=True``) send one for every possible
agent. A name outside ``possible_agents`` raises ``ValueError``, as does a missing live worker.

### Arguments (keyword-only; unknown or out-of-range values raise ``ValueError``)
Every field of :class:`cg_envs.core.hct_sim.HCTConfig` (``n_workers``, ``n_cargos``, ``dim``, ``max_cycles``,
``weight_fraction``, ...), plus ``render_mode`` in ``{None, "human", "rgb_array"}``.

### Rendering
``rgb_array``: a ``(512, 512, 3) uint8`` top-down frame.

### Version history
* v0: initial release.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from cg_envs.core.hct_sim import HCTConfig, HCTSim
from cg_envs.parallel_view import BatchedParallelEnv, ValidatingAECWrapper


class HCTParallelEnv(BatchedParallelEnv):
    """HCT as a PettingZoo ``ParallelEnv`` (see the module docstring for the specification)."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "hct_v0",
        "render_modes": ["human", "rgb_array"],
        "is_parallelizable": True,
        "render_fps": 10,
    }
    agent_prefix = "worker"
    _config_cls = HCTConfig
    _sim_cls = HCTSim
    sim: HCTSim  # the core _sim_cls builds

    def _make_frame(self) -> np.ndarray:
        from cg_envs.render.hct_render import render_hct

        return render_hct(self.sim, 0)


def parallel_env(**kwargs: Any) -> HCTParallelEnv:
    """The HCT ParallelEnv (keyword-only arguments, see the module docstring)."""
    return HCTParallelEnv(**kwargs)


def raw_env(**kwargs: Any) -> ValidatingAECWrapper:
    """HCT as an AEC env without the order-enforcing wrapper (a bad action is refused when given)."""
    return ValidatingAECWrapper(HCTParallelEnv(**kwargs))


def env(**kwargs: Any) -> OrderEnforcingWrapper:
    """HCT as an AEC env (PettingZoo's standard wrappers applied)."""
    return OrderEnforcingWrapper(raw_env(**kwargs))
