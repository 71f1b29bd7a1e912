"""How the spread positive control's PPO loss splits its gradient between actor and critic, on the first rollout.

    python benchmarks/spread_grad_norms.py --actions discrete --reward-norm none returns

Builds the model of ``benchmarks/positive_control_spread.py`` (the same config, env and wrappers), collects one
rollout with the untrained policy and, on its first minibatch, back-propagates the policy-gradient term and
``vf_coef x`` the value term separately, printing the L2 norm of each term's gradient on the actor's and on
the critic's parameters. Why it matters: SB3's PPO clips the *joint* gradient to ``max_grad_norm`` (0.5 here)
before Adam's step, so a critic gradient far above the actor's scales the actor's gradient down by the same
factor; Adam undoes a constant factor, but not once the scaled per-parameter gradients approach its ``eps``
(1e-5). Spread's raw team rewards make returns of tens, hence a value loss of hundreds; reward normalisation
(``--reward-norm returns``) brings it to order one. No training is done.
"""

from __future__ import annotations

import argparse
import os
import sys

import torch as th

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import positive_control_spread as pc  # noqa: E402  (a sibling script, not a package)


def grad_norms(method: str, actions: str, reward_norm: str, seed: int, n_envs: int) -> dict[str, float]:
    """Gradient norms of the first minibatch of one rollout (module docstring); also the returns' scale."""
    from stable_baselines3.common.callbacks import CallbackList

    cfg, _, model = pc.build_model(method, seed, n_envs, continuous_actions=actions == "continuous",
                                   ent_coef=0.01 if actions == "discrete" else None, reward_norm=reward_norm)
    model._setup_learn(10**6, CallbackList([]))
    model.collect_rollouts(model.env, model._init_callback(None), model.rollout_buffer, model.n_steps)
    data = next(model.rollout_buffer.get(model.batch_size))
    policy = model.policy
    acts = data.actions.long().flatten() if actions == "discrete" else data.actions
    values, log_prob, _ = policy.evaluate_actions(data.observations, acts)
    adv = (data.advantages - data.advantages.mean()) / (data.advantages.std() + 1e-8)
    terms = {"policy": -(adv * th.exp(log_prob - data.old_log_prob)).mean(),
             "value": cfg.ppo.vf_coef * ((data.returns - values.flatten()) ** 2).mean()}
    out = {"returns_mean": data.returns.mean().item(), "returns_std": data.returns.std().item()}
    for name, loss in terms.items():
        policy.optimizer.zero_grad()
        loss.backward(retain_graph=True)
        for part in ("actor", "critic"):
            sq = [p.grad.pow(2).sum() for n, p in policy.named_parameters()
                  if n.startswith(part) and p.grad is not None]
            out[f"{name}->{part}"] = float(th.stack(sq).sum().sqrt()) if sq else 0.0
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", nargs="+", choices=["ippo", "mappo"], default=["ippo", "mappo"])
    parser.add_argument("--actions", choices=pc.ACTIONS, default="discrete")
    parser.add_argument("--reward-norm", nargs="+", choices=["none", "returns"], default=["none", "returns"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-envs", type=int, default=64)
    args = parser.parse_args()
    th.set_num_threads(1)
    print(f"spread, {args.actions} actions, seed {args.seed}, {args.n_envs} envs; gradient L2 norms of the first "
          "minibatch of the untrained policy's first rollout")
    print("| method | reward norm | returns mean (std) | policy term: actor | value term: critic | critic / actor |")
    print("|---|---|---|---|---|---|")
    for method in args.methods:
        for norm in args.reward_norm:
            g = grad_norms(method, args.actions, norm, args.seed, args.n_envs)
            ratio = g["value->critic"] / max(g["policy->actor"], 1e-12)
            print(f"| {method} | {norm} | {g['returns_mean']:.2f} ({g['returns_std']:.2f}) | "
                  f"{g['policy->actor']:.4f} | {g['value->critic']:.4f} | {ratio:.0f} |")


if __name__ == "__main__":
    main()
