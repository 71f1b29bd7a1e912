"""AII: Anti-Invasion Interception (version 0).

Hunters must join in threes to push invaders away from the landmarks they are heading for. The reward is
sparse by default: nothing until the episode ends, then +1 (all landmarks survived) or -1 (one was destroyed).

| | |
|---|---|
| Import | ``from cg_envs import aii_v0`` |
| Agents | ``hunter_0`` .. ``hunter_{H-1}`` (H = ``n_hunters`` = 15) |
| Action space | ``Box(-1, 1, (3,), float32)`` per hunter: a force direction; norm > 1 is scaled to 1 |
| Observation space | ``Box(-inf, inf, (obs_dim,), float32)``; obs_dim = 7 + 6(H-1) + 7I + 7L = 168 |
| State space | ``Box(-inf, inf, (6H + 7I + 4L + 1,), float32)`` = 150 |
| Parallel API | yes (native); AEC through PettingZoo's ``parallel_to_aec``, each action checked as it is given |

### Entities and dynamics
* ``n_hunters=15`` hunters (agents), ``n_invaders=5`` scripted invaders, ``n_landmarks=6`` static landmarks.
* Every mover: ``v <- 0.75 v + (20 u / 14) 0.1``, speed capped at 0.6 on the full 3-D norm,
  ``x <- x + 0.1 v`` (terminal speed 0.571). The reference caps only the x-y speed; we do not copy that.
* Invaders pick the landmark nearest to them at reset and push toward it every step (unit direction),
  never retargeting. An invader with ``n`` hunters within ``hold_radius=0.3`` (inclusive) has its own force
  scaled by ``1 - 0.55 n`` (not clamped): one hunter slows it, two about balance it (a slight reversal, -0.1),
  three reverse it.
* Order inside a step: hold counts from the positions at the start of the step; all movers integrate;
  then loss, threat-cleared and time limit are tested on the new positions.

### Observation of hunter i (all relative quantities are "other minus own")
| offset | size | content |
|---|---|---|
| 0 | 3 | own position |
| 3 | 3 | own velocity |
| 6 | 1 | time fraction t / max_cycles |
| 7 | 6 (H-1) | every other hunter in index order: relative position (3), relative velocity (3) |
| 7 + 6(H-1) | 7 I | every invader: relative position (3), relative velocity (3), hunters holding it now / 3 |
| 7 + 6(H-1) + 7I | 7 L | every landmark: relative position (3), relative velocity (3; = -own velocity), alive flag |

### State (``state()``)
Hunters (position, velocity) x H, invaders (position, velocity, holders / 3) x I, landmarks (position,
alive) x L, time fraction.

### Rewards (team reward, the same for every hunter)
* ``reward_mode="sparse"`` (default, the paper): -1 on the step a landmark is destroyed, +1 on a win, 0
  otherwise.
* ``reward_mode="intercept_bonus"`` (the reference's config): additionally +0.05 the first time each invader
  is held by >= 3 hunters (counted with the start-of-step hold counts, i.e. the holds that act on it).
* ``reward_mode="dense_diagnostic"`` (ours; a diagnostic for learners, not the paper's benchmark): the sparse
  reward plus, every step, ``dense_scale * (phi(t+1) - phi(t))`` (``dense_scale=1.0``) with the potential
  ``phi = sum_i (d_i - c_i)`` over every invader: ``d_i`` its distance to its own goal landmark (the one it
  heads for), ``c_i`` the mean distance to its ``min(3, H)`` nearest hunters. Closing in on an invader and
  pushing it away from its goal both pay. Potential-based shaping with gamma = 1 (Ng, Harada & Russell 1999):
  an episode's shaping sums to ``dense_scale * (phi(T) - phi(0))``, of the order of the +1/-1 at the default
  scale (chosen so that a learner gets a signal), so success is read from the win condition, not the sign.
  It exists to check that a learner can learn at all (a positive control when the sparse task scores 0%);
  success is the same win condition in every mode.

### Start state (reference values)
Hunters uniform in ``[-1.25, 1.25]^3`` at rest. Invaders at distance ``U[4.0, 4.4]`` from the origin,
azimuth ``U(-pi, pi)``, elevation ``U(-0.35 pi, 0.35 pi)``, at rest. Landmarks on a ring of radius 1 in
z = 0, evenly spaced, random phase.

### Episode end (``terminated`` for every hunter; never truncated)
* Loss: an invader within ``0.3`` (inclusive) of any landmark (not only its own). A loss beats a win in the
  same step.
* Win: ``max_cycles=140`` steps survived, or every invader farther than ``1.11 * 4.0 = 4.44`` from the
  origin (threat cleared). The horizon is part of the task, and the time fraction is observed, so the
  time limit is a termination, not a truncation.
* The last step's infos hold ``is_success``.

### Arguments (keyword-only; unknown or out-of-range values raise ``ValueError``)
Every field of :class:`cg_envs.core.aii_sim.AIIConfig` (``n_hunters``, ``n_invaders``, ``n_landmarks``,
``max_cycles``, ``reward_mode``, ``push_per_hunter``, ``hold_radius``, ...), plus ``render_mode`` in
``{None, "human", "rgb_array"}``. The paper's constraint ``n_L >= n_I = n_A / 3`` holds for the defaults;
other sizes are allowed.

### Rendering
``rgb_array``: a ``(512, 1024, 3) uint8`` frame, top view (x-y) beside side view (x-z).

### Version history
* v0: initial release.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from cg_envs.core.aii_sim import AIIConfig, AIISim
from cg_envs.parallel_view import BatchedParallelEnv, ValidatingAECWrapper


class AIIParallelEnv(BatchedParallelEnv):
    """AII as a PettingZoo ``ParallelEnv`` (see the module docstring for the specification)."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "aii_v0",
        "render_modes": ["human", "rgb_array"],
        "is_parallelizable": True,
        "render_fps": 10,
    }
    agent_prefix = "hunter"
    _config_cls = AIIConfig
    _sim_cls = AIISim
    sim: AIISim  # the core _sim_cls builds

    def _make_frame(self) -> np.ndarray:
        from cg_envs.render.aii_render import render_aii

        return render_aii(self.sim, 0)


def parallel_env(**kwargs: Any) -> AIIParallelEnv:
    """The AII ParallelEnv (keyword-only arguments, see the module docstring)."""
    return AIIParallelEnv(**kwargs)


def raw_env(**kwargs: Any) -> ValidatingAECWrapper:
    """AII as an AEC env without the order-enforcing wrapper (a bad action is refused when given)."""
    return ValidatingAECWrapper(AIIParallelEnv(**kwargs))


def env(**kwargs: Any) -> OrderEnforcingWrapper:
    """AII as an AEC env (PettingZoo's standard wrappers applied)."""
    return OrderEnforcingWrapper(raw_env(**kwargs))
