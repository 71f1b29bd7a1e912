"""Bad input gets a clear error that names the problem, and leaves the env usable."""

from __future__ import annotations

import numpy as np
import pytest

from cg_envs import aii_v0, hct_v0


def fresh(module, **kwargs):
    env = module.parallel_env(**kwargs)
    env.reset(seed=0)
    return env


def good_actions(env):
    return {a: np.zeros(env.action_space(a).shape, np.float32) for a in env.agents}


@pytest.mark.parametrize("module", [aii_v0, hct_v0])
@pytest.mark.parametrize(
    "corrupt, message",
    [
        (lambda acts, a: acts.__setitem__(a, np.array([np.nan] * len(acts[a]))), "finite"),
        (lambda acts, a: acts.__setitem__(a, np.array([np.inf] * len(acts[a]))), "finite"),
        (lambda acts, a: acts.__setitem__(a, np.zeros(7)), "shape"),
        (lambda acts, a: acts.__setitem__(a, np.zeros((1, len(acts[a])))), "shape"),
        (lambda acts, a: acts.__setitem__(a, np.array(["a"] * len(acts[a]))), "dtype"),
        (lambda acts, a: acts.__setitem__(a, np.zeros(len(acts[a]), dtype=complex)), "dtype"),
        (lambda acts, a: acts.pop(a), "missing"),
        (lambda acts, a: acts.__setitem__("intruder_0", acts[a]), "unknown"),
    ],
)
def test_bad_actions_raise_and_leave_env_usable(module, corrupt, message):
    env = fresh(module)
    state_before = env.state().copy()
    acts = good_actions(env)
    victim = env.agents[3]
    corrupt(acts, victim)
    with pytest.raises(ValueError, match=message) as info:
        env.step(acts)
    if message not in ("unknown",):
        assert victim in str(info.value)
    np.testing.assert_array_equal(env.state(), state_before)
    env.step(good_actions(env))  # still usable
    assert env.sim.t[0] == 1


@pytest.mark.parametrize("module", [aii_v0, hct_v0])
def test_step_before_reset_and_after_end(module):
    env = module.parallel_env(max_cycles=3)
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})
    env.reset(seed=0)
    while env.agents:
        env.step(good_actions(env))
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})
    env.reset(seed=1)
    env.step(good_actions(env))


@pytest.mark.parametrize("module", [aii_v0, hct_v0])
def test_not_a_dict(module):
    env = fresh(module)
    with pytest.raises(ValueError, match="dict"):
        env.step(np.zeros((env.num_agents, 3)))


@pytest.mark.parametrize(
    "module, kwargs, name",
    [
        (aii_v0, dict(n_hunters=0), "n_hunters"),
        (aii_v0, dict(max_cycles=-5), "max_cycles"),
        (aii_v0, dict(reward_mode="shaped"), "reward_mode"),
        (aii_v0, dict(push_per_hunter=-1.0), "push_per_hunter"),
        (aii_v0, dict(render_mode="ansi"), "render_mode"),
        (aii_v0, dict(bogus=1), "bogus"),
        (hct_v0, dict(n_workers=0), "n_workers"),
        (hct_v0, dict(n_cargos=0), "n_cargos"),
        (hct_v0, dict(dim=4), "dim"),
        (hct_v0, dict(weight_fraction=1.5), "weight_fraction"),
        (hct_v0, dict(render_mode="video"), "render_mode"),
        (hct_v0, dict(n_worker=3), "n_worker"),
    ],
)
def test_bad_constructor_arguments(module, kwargs, name):
    with pytest.raises(ValueError, match=name):
        module.parallel_env(**kwargs)


def test_keyword_only_construction():
    with pytest.raises(TypeError):
        aii_v0.AIIParallelEnv(None, 15)


@pytest.mark.parametrize("module", [aii_v0, hct_v0])
def test_bad_seed(module):
    env = module.parallel_env()
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    env.reset(seed=0)
