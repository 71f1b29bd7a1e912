"""CI: the package installed without extras (a fresh venv, no torch) runs the envs, the Gymnasium ids and
``cg-agent rollout``, and ``cg-agent train`` names the extra to install. Prints the wall time of each step."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import time

t0 = time.perf_counter()
for heavy in ("torch", "stable_baselines3", "matplotlib", "imageio", "PIL", "supersuit", "tensorboard"):
    assert importlib.util.find_spec(heavy) is None, f"{heavy} is installed without extras"

import numpy as np  # noqa: E402

import cg_envs  # noqa: E402
from cg_envs import aii_v0, hct_v0  # noqa: E402
from cg_envs.policies import ScriptedHCT  # noqa: E402

print(f"import cg_envs: {time.perf_counter() - t0:.2f} s")
for module in (aii_v0, hct_v0):
    t = time.perf_counter()
    env = module.parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    steps = 0
    while env.agents:
        env.step({a: env.action_space(a).sample() for a in env.agents})
        steps += 1
    try:  # frames need Pillow (the render extra); without it the error says what to install
        assert env.render().dtype == np.uint8
    except ImportError as exc:
        assert "pillow" in str(exc).lower(), exc
    print(f"{env.metadata['name']}: one random episode, {steps} steps, {time.perf_counter() - t:.2f} s")

env, policy = hct_v0.parallel_env(), ScriptedHCT()
env.reset(seed=0)
total = 0.0
while env.agents:
    actions = policy.act(env.sim)[0]
    _, rewards, _, _, _ = env.step({a: actions[env.agent_name_mapping[a]] for a in env.agents})
    total += next(iter(rewards.values()))
assert abs(total - 1.8) < 1e-6, total
print(f"hct_v0 scripted episode: return {total:.1f}")

import gymnasium  # noqa: E402

cg = gymnasium.make("cg_agent:cg_agent/HCT-CG-v0", t_deg=15)
cg.reset(seed=0)
cg.step(cg.action_space.sample())
assert "torch" not in sys.modules and cg_envs.REGISTRY
print("gymnasium.make('cg_agent:cg_agent/HCT-CG-v0'): ok")

out = subprocess.run(["cg-agent", "rollout", "--env", "hct", "--episodes", "3"], capture_output=True, text=True)
assert out.returncode == 0 and '"success_rate": 1.0' in out.stdout, (out.stdout, out.stderr)
print("cg-agent rollout:", out.stdout.strip())
out = subprocess.run(["cg-agent", "train", "--env", "aii", "--episodes", "1"], capture_output=True, text=True)
assert out.returncode == 2 and "cg-marl[agent]" in out.stderr, (out.returncode, out.stderr)
print("cg-agent train without the agent extra:", out.stderr.strip())
print(f"core-only checks: {time.perf_counter() - t0:.1f} s")
