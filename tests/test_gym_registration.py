"""``gymnasium.make`` of the single-controller envs: ids, keyword pass-through, env checkers, plain imports."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest

import cg_agent  # noqa: F401  (registers the ids)
from cg_agent.cg_core import CGConfig
from cg_agent.cg_env import CGEnv
from cg_agent.registration import env_ids

ENV_IDS = env_ids()

SMALL = {"aii": dict(n_hunters=6, n_invaders=2, n_landmarks=3), "hct": dict(n_workers=10, n_cargos=2)}


@pytest.mark.parametrize("env", ["aii", "hct"])
def test_ids_are_registered(env):
    assert ENV_IDS == {"aii": "cg_agent/AII-CG-v0", "hct": "cg_agent/HCT-CG-v0"}
    made = gymnasium.make(ENV_IDS[env])
    assert isinstance(made.unwrapped, CGEnv)
    assert made.unwrapped.config == CGConfig(env=env).resolved() == CGEnv(CGConfig(env=env)).config
    assert made.spec.id == ENV_IDS[env]


@pytest.mark.parametrize("env", ["aii", "hct"])
def test_keywords_reach_the_config_and_the_env_is_the_same(env):
    """Keywords of make are CGConfig fields; the made env plays exactly as a CGEnv built by hand."""
    fields = dict(n_clusters=3, t_deg=4, env_kwargs=SMALL[env], graph_seed=5)
    made = gymnasium.make(ENV_IDS[env], **fields)
    by_hand = CGEnv(CGConfig(env=env, **fields))
    assert made.unwrapped.config == by_hand.config
    assert made.unwrapped.config.n_clusters == 3 and made.unwrapped.config.t_deg == 4
    assert made.unwrapped.core.sim.n_agents == next(iter(SMALL[env].values()))
    rng = np.random.default_rng(0)
    for seed in (0, 1):
        obs, _ = made.reset(seed=seed)
        ref, _ = by_hand.reset(seed=seed)
        ended = False
        while not ended:
            for k in obs:
                np.testing.assert_array_equal(obs[k], ref[k])
            action = rng.integers(0, made.action_space.nvec)
            obs, reward, ended, truncated, info = made.step(action)
            ref, ref_reward, ref_ended, _, ref_info = by_hand.step(action)
            assert (reward, ended, truncated) == (ref_reward, ref_ended, False)
        assert info["is_success"] == ref_info["is_success"]


def test_bad_keywords_raise():
    with pytest.raises(ValueError, match="bogus"):
        gymnasium.make(ENV_IDS["aii"], bogus=1)
    with pytest.raises(ValueError, match="t_deg"):
        gymnasium.make(ENV_IDS["hct"], t_deg=0)
    with pytest.raises(ValueError, match="render_mode"):
        gymnasium.make(ENV_IDS["hct"], render_mode="human")


def test_render_mode_passes_through():
    made = gymnasium.make(ENV_IDS["hct"], render_mode="rgb_array", env_kwargs=SMALL["hct"])
    made.reset(seed=0)
    frame = made.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3


@pytest.mark.parametrize("env", ["aii", "hct"])
def test_gymnasium_and_sb3_env_checkers_pass_on_made_envs(env):
    pytest.importorskip("stable_baselines3")
    from gymnasium.utils.env_checker import check_env as gymnasium_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unbounded Box and 2-D Dict entries are warnings, not errors
        gymnasium_check_env(gymnasium.make(ENV_IDS[env], env_kwargs=SMALL[env]).unwrapped, skip_render_check=True)
        sb3_check_env(gymnasium.make(ENV_IDS[env], env_kwargs=SMALL[env]).unwrapped)


def test_module_prefix_makes_without_an_import_and_without_torch():
    """In a fresh interpreter: the bare id is unknown until cg_agent is imported; ``cg_agent:ID`` imports it,
    and neither registering nor making the env imports torch."""
    code = (
        "import sys, gymnasium\n"
        "try:\n"
        "    gymnasium.make('cg_agent/AII-CG-v0')\n"
        "    sys.exit('made without cg_agent imported')\n"
        "except gymnasium.error.Error:\n"
        "    pass\n"
        "env = gymnasium.make('cg_agent:cg_agent/AII-CG-v0', t_deg=3)\n"
        "env.reset(seed=0)\n"
        "env.step(env.action_space.sample())\n"
        "assert env.unwrapped.config.t_deg == 3\n"
        "assert 'torch' not in sys.modules, 'torch was imported'\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
