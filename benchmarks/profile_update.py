"""Where one CG-MARL update spends its time: rollout collection vs gradient steps, in samples/s.

    python benchmarks/profile_update.py --env aii --updates 3 [--set ppo.n_epochs=16 ...]

Builds the run exactly as ``cg-agent train`` does (embedded config plus ``--set`` overrides), then times
``collect_rollouts`` (policy forward + CGVecEnv, n_envs x n_steps decisions) and ``train`` (n_epochs passes of
forward + backward + Adam over the rollout) separately for a few updates and prints the split.
"""

from __future__ import annotations

import argparse
import os
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", choices=["aii", "hct"], default="aii")
    parser.add_argument("--updates", type=int, default=3)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()

    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.vec_env import VecMonitor

    from cg_agent.cg_vec_env import CGVecEnv
    from cg_agent.train import make_model
    from cg_agent.train_config import load_config

    cfg = load_config(args.env, None, args.set, episodes=1)
    torch.set_num_threads(cfg.torch_threads)
    venv = CGVecEnv(cfg.cg_config(), n_envs=cfg.n_envs)
    venv.seed(cfg.seed)
    model = make_model(cfg, VecMonitor(venv))
    rollout = cfg.n_envs * cfg.ppo.n_steps
    model._setup_learn(rollout * (args.updates + 1), CallbackList([]))
    callback = model._init_callback(None)
    print(f"{args.env}: n_envs={cfg.n_envs} n_steps={cfg.ppo.n_steps} ({rollout} samples/update) "
          f"n_epochs={cfg.ppo.n_epochs} batch={cfg.ppo.batch_size} width={cfg.policy.width} "
          f"n_blocks={cfg.policy.n_blocks} torch_threads={cfg.torch_threads} load={os.getloadavg()[0]:.1f}")
    for update in range(args.updates):
        steps_before = venv.core.env_steps
        start = time.perf_counter()
        model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=cfg.ppo.n_steps)
        mid = time.perf_counter()
        model.train()
        end = time.perf_counter()
        roll, grad = mid - start, end - mid
        env_steps = venv.core.env_steps - steps_before
        print(f"update {update + 1}: rollout {roll:.2f} s ({rollout / roll:,.0f} decisions/s, "
              f"{env_steps / roll:,.0f} env-steps/s), train {grad:.2f} s "
              f"({rollout * cfg.ppo.n_epochs / grad:,.0f} samples/s), train share {grad / (roll + grad):.0%}")


if __name__ == "__main__":
    main()
