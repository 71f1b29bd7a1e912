"""The PettingZoo conformance battery on both envs, default and small configs."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, render_test, state_test
from pettingzoo.utils.conversions import parallel_to_aec
from pettingzoo.utils.wrappers import RecordVideoParallel

from tests.conftest import ENV_CASES, BoundModule

pytestmark = pytest.mark.filterwarnings("ignore:.*observation space value is.*infinity")


@pytest.mark.parametrize("module, kwargs", ENV_CASES)
def test_parallel_api(module, kwargs):
    parallel_api_test(module.parallel_env(**kwargs), num_cycles=200)


@pytest.mark.parametrize("module, kwargs", ENV_CASES)
def test_aec_api_checks_obs_against_spaces(module, kwargs):
    api_test(parallel_to_aec(module.parallel_env(**kwargs)), num_cycles=200)
    api_test(module.env(**kwargs), num_cycles=50)


@pytest.mark.parametrize("module, kwargs", ENV_CASES)
def test_max_cycles(module, kwargs):
    max_cycles_test(BoundModule(module, **kwargs))


@pytest.mark.parametrize("module, kwargs", ENV_CASES)
def test_render(module, kwargs):
    render_test(lambda render_mode=None: module.env(render_mode=render_mode, **kwargs))


@pytest.mark.parametrize("module, kwargs", ENV_CASES)
def test_state(module, kwargs):
    state_test(module.env(**kwargs), module.parallel_env(**kwargs), num_cycles=20)


@pytest.mark.parametrize("module, kwargs", ENV_CASES)
def test_observations_are_in_their_spaces_all_episode(module, kwargs):
    env = module.parallel_env(**kwargs)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    while env.agents:
        for a, o in obs.items():
            assert env.observation_space(a).contains(o), a
        assert env.state_space.contains(env.state())
        obs, *_ = env.step({a: rng.uniform(-1, 1, env.action_space(a).shape) for a in env.agents})


@pytest.mark.parametrize("module, kwargs", ENV_CASES)
def test_pickle_round_trip(module, kwargs):
    env = module.parallel_env(**kwargs)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.config == env.config and clone.possible_agents == env.possible_agents
    a, _ = env.reset(seed=11)
    b, _ = clone.reset(seed=11)
    for agent in a:
        np.testing.assert_array_equal(a[agent], b[agent])


@pytest.mark.parametrize("module, kwargs", ENV_CASES)
def test_record_video_parallel(module, kwargs, tmp_path):
    env = RecordVideoParallel(
        module.parallel_env(render_mode="rgb_array", max_cycles=12, **kwargs),
        str(tmp_path),
        episode_trigger=lambda e: e == 0,
    )
    env.reset(seed=0)
    while env.agents:
        env.step({a: env.action_space(a).sample() for a in env.agents})
    env.reset(seed=1)  # finishing the episode writes the video
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 0


@pytest.mark.parametrize("module, kwargs", ENV_CASES)
def test_metadata(module, kwargs):
    env = module.parallel_env(**kwargs)
    assert env.metadata["render_modes"] == ["human", "rgb_array"]
    assert env.metadata["is_parallelizable"] is True and env.metadata["render_fps"] > 0
    assert env.metadata["name"].endswith("_v0")
    agent = env.possible_agents[0]
    assert env.observation_space(agent) is env.observation_space(agent)
    assert env.observation_space(agent).dtype == np.float32
