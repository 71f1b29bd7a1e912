"""benchmarks/noop_by_phase.py counts each half's no-ops per phase exactly."""

from __future__ import annotations

import numpy as np
import pytest

from cg_agent.cg_core import CGConfig, CGCore
from tests.helpers import benchmark_module


class Stub:
    """A model whose ``predict`` never moves an agent (ACG 0 -> 0), and moves a designation (CDG 0 -> 1) in the
    head start only (the observation's time below ``head_start_steps / max_cycles``)."""

    def __init__(self, threshold: float) -> None:
        self.threshold = threshold

    def predict(self, obs, deterministic=False):
        act = np.zeros((len(obs["time"]), 4), dtype=np.int64)
        act[obs["time"][:, 0] < self.threshold, 3] = 1
        return act, None


class Cfg:
    def __init__(self, env: str) -> None:
        self.env = env

    def cg_config(self) -> CGConfig:
        return CGConfig(env=self.env)


@pytest.mark.parametrize("env", ["aii", "hct"])
def test_shares_by_phase(env):
    mod = benchmark_module("noop_by_phase")
    core = CGCore(CGConfig(env=env), 1)
    graph_init = (core.graph.init_cluster_of.copy(), core.graph.init_target_of.copy())
    spec = core.config
    stub = Stub(spec.head_start_steps / core.sim.max_cycles)
    out = mod.noop_shares(stub, Cfg(env), graph_init, 6, seed=0, deterministic=True)
    n_head, ac, cd = out["head start"]
    assert n_head == 6 * spec.head_start_steps * spec.head_start_moves
    assert (ac, cd) == (1.0, 0.0)
    n_after, ac, cd = out["after"]
    assert n_after > 0 and (ac, cd) == (1.0, 1.0)
