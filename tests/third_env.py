"""A tiny third benchmark, "rendezvous", registered by tests to show that a new env touches one place.

N agents on the plane must all come within ``radius`` of one goal before ``max_cycles`` steps. Agents move
by their action (unit-clipped, ``speed`` per step); the team reward is +1 on success and -1 at the time limit.
Its Cooperation-Graph facts (``CG``): one target, the goal; the reference schedule fields are made up.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cg_agent.env_specs import CGEnvSpec
from cg_agent.scripted_cg import RandomAdjustments
from cg_envs import EnvEntry
from cg_envs.core.batched import BatchedSim, StepResult, validate_config_kwargs
from cg_envs.core.kinematics import clip_unit_norm


@dataclass(frozen=True)
class RendezvousConfig:
    """Constants of the tiny benchmark."""

    n_agents: int = 4
    """Agents N."""
    radius: float = 0.15
    """Distance to the goal at which an agent has arrived."""
    speed: float = 0.1
    """Distance covered per step at full thrust."""
    max_cycles: int = 30
    """Time limit in steps."""

    @classmethod
    def from_kwargs(cls, **kwargs) -> RendezvousConfig:
        """Build from keywords, rejecting unknown ones."""
        validate_config_kwargs(cls, kwargs)
        return cls(**kwargs)


class RendezvousSim(BatchedSim):
    """``B`` slots of the tiny benchmark (batch-first arrays: ``pos``/``vel`` ``(B, N, 2)``, ``goal`` ``(B, 2)``)."""

    slot_arrays = (*BatchedSim.slot_arrays, "pos", "vel", "goal")

    def __init__(self, config: RendezvousConfig | None = None, n_envs: int = 1) -> None:
        self.config = config or RendezvousConfig()
        self.n_agents, self.act_dim, self.obs_dim, self.state_dim = self.config.n_agents, 2, 4, 2
        self.max_cycles = self.config.max_cycles
        super().__init__(n_envs)
        self.pos = np.zeros((self.n_envs, self.n_agents, 2))
        self.vel = np.zeros_like(self.pos)
        self.goal = np.zeros((self.n_envs, 2))

    @property
    def agent_pos(self) -> np.ndarray:
        """Agent positions ``(B, N, 2)``."""
        return self.pos

    @property
    def agent_vel(self) -> np.ndarray:
        """Agent velocities ``(B, N, 2)``."""
        return self.vel

    def _reset_slot(self, b: int, rng: np.random.Generator) -> None:
        self.pos[b] = rng.uniform(-1.0, 1.0, (self.n_agents, 2))
        self.vel[b] = 0.0
        self.goal[b] = rng.uniform(-0.5, 0.5, 2)

    def _step(self, actions: np.ndarray) -> StepResult:
        self.vel = clip_unit_norm(actions.astype(np.float64)) * self.config.speed
        self.pos = self.pos + self.vel
        arrived = (np.linalg.norm(self.pos - self.goal[:, None], axis=-1) <= self.config.radius).all(-1)
        timeout = self.t >= self.max_cycles
        ended = arrived | timeout
        reward = np.where(arrived, 1.0, np.where(timeout, -1.0, 0.0))
        return StepResult(reward=reward, terminated=ended, success=arrived)

    def observations(self, out: np.ndarray | None = None) -> np.ndarray:
        """Each agent's position and its offset to the goal, ``(B, N, 4)`` float32."""
        obs = np.concatenate([self.pos, self.goal[:, None] - self.pos], axis=-1).astype(np.float32)
        if out is not None:
            out[...] = obs
            return out
        return obs

    def state(self) -> np.ndarray:
        """The goal, ``(B, 2)`` float32."""
        return self.goal.astype(np.float32)


class RendezvousTargets:
    """Target table: the goal only."""

    def __init__(self, sim: RendezvousSim, gathering_points: bool | None = None) -> None:
        self.gather = np.zeros((0, 2))
        self.n_targets, self.names, self.agent_dim, self.target_dim = 1, ["goal"], 4, 2

    def kinematics(self, sim: RendezvousSim) -> tuple[np.ndarray, np.ndarray]:
        """Goal position and (zero) velocity, each ``(B, 1, 2)``."""
        return sim.goal[:, None, :], np.zeros((sim.n_envs, 1, 2))

    def agent_features(self, sim: RendezvousSim) -> np.ndarray:
        """``(B, N, 4)``: position, velocity."""
        return np.concatenate([sim.pos, sim.vel], axis=-1).astype(np.float32)

    def target_features(self, sim: RendezvousSim) -> np.ndarray:
        """``(B, 1, 2)``: the goal's position."""
        return sim.goal[:, None, :].astype(np.float32)


def render_rendezvous(sim: RendezvousSim, b: int = 0, size: int = 64, **_) -> np.ndarray:
    """A blank frame (the tests do not look at it)."""
    return np.zeros((size, size, 3), dtype=np.uint8)


CG = CGEnvSpec(
    targets=RendezvousTargets,
    defaults={"n_clusters": 2, "t_deg": 5, "head_start_steps": 1, "head_start_moves": 2},
    scripted=RandomAdjustments,
    config=str(Path(__file__).with_name("rendezvous.toml")),
    gym_id="cg_agent/Rendezvous-CG-v0",
)

ENTRY = EnvEntry(
    module=__name__,
    sim=f"{__name__}:RendezvousSim",
    config=f"{__name__}:RendezvousConfig",
    renderer=f"{__name__}:render_rendezvous",
    cg=f"{__name__}:CG",
)
"""The one registry entry that makes the benchmark known to ``cg_envs`` and ``cg_agent``."""
