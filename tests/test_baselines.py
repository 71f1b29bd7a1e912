"""Raw-action baselines: independent weights really are independent, MAPPO's inputs, the dict observation,
evaluation, and the ``cg-agent baseline`` command (tiny budgets, resume, floors, bad input)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch as th

from baselines.agent_obs import AgentDictObs
from baselines.agent_policy import AgentMLPPolicy
from baselines.agent_vec_env import AgentVecEnv
from baselines.config import LEARNING_METHODS, METHODS, load_baseline_config
from baselines.train import evaluate_agents, make_baseline_model, train_baseline
from tests.helpers import cli, rows

TINY = ["n_envs=2", "eval_episodes=3", "eval_every=1", "checkpoint_every=1", "ppo.n_steps=8", "ppo.batch_size=60",
        "ppo.n_epochs=1", "net.hidden=[8]", "env_kwargs={max_cycles=20}"]


def tiny(method: str, env: str = "aii", **top):
    return load_baseline_config(method, env, None, TINY, seed=0, **top)


def policy_for(method: str, env: str = "aii", n_envs: int = 2) -> tuple[AgentMLPPolicy, AgentDictObs]:
    venv = AgentDictObs(AgentVecEnv(env, n_envs=n_envs), with_state=method == "mappo")
    model = make_baseline_model(tiny(method, env, episodes=1), venv)
    return model.policy, venv


def batch(venv: AgentDictObs) -> dict[str, th.Tensor]:
    venv.seed(3)
    obs = venv.reset()
    return {k: th.as_tensor(v) for k, v in obs.items()}


def test_banked_gradient_touches_only_its_agent():
    policy, venv = policy_for("ippo_independent")
    obs = batch(venv)
    N = venv.venv.n_agents
    mine = {k: v[obs["agent"][:, 0] == 0] for k, v in obs.items()}  # agent 0's samples only
    assert mine["obs"].shape[0] == venv.venv.n_envs
    before = {n: p.detach().clone() for n, p in policy.named_parameters()}
    values, log_prob, entropy = policy.evaluate_actions(mine, th.full((mine["obs"].shape[0], 3), 0.3))
    loss = -(log_prob.mean()) + values.pow(2).mean() - entropy.mean()
    policy.optimizer.zero_grad()
    loss.backward()
    policy.optimizer.step()
    for name, p in policy.named_parameters():
        assert p.shape[0] == N, name  # every parameter is a bank of N slices
        changed = (p.detach() != before[name]).flatten(1).any(1)
        assert changed[0], f"{name}: agent 0's slice did not move"
        assert not changed[1:].any(), f"{name}: slices {th.flatnonzero(changed[1:]) + 1} moved"


def test_shared_gradient_moves_the_shared_weights():
    """The counterpart: in IPPO one agent's samples move the one shared parameter set."""
    policy, venv = policy_for("ippo")
    obs = batch(venv)
    mine = {k: v[obs["agent"][:, 0] == 0] for k, v in obs.items()}
    before = [p.detach().clone() for p in policy.parameters()]
    values, log_prob, _ = policy.evaluate_actions(mine, th.full((mine["obs"].shape[0], 3), 0.3))
    (-(log_prob.mean()) + values.pow(2).mean()).backward()
    policy.optimizer.step()
    assert all(p.shape[0] == 1 for p in policy.parameters())
    assert all((p.detach() != b).any() for p, b in zip(policy.parameters(), before, strict=True))


def test_banked_forward_equals_each_agents_own_network():
    policy, venv = policy_for("ippo_independent")
    obs = batch(venv)
    actions, values, _ = policy(obs, deterministic=True)
    for i in (0, 7, 14):
        rows_i = obs["agent"][:, 0] == i
        x = obs["obs"][rows_i]
        h = th.tanh(x @ policy.actor.weights[0][i] + policy.actor.biases[0][i])
        mean = h @ policy.actor.weights[1][i] + policy.actor.biases[1][i]
        th.testing.assert_close(actions[rows_i], mean)
        hv = th.tanh(x @ policy.critic.weights[0][i] + policy.critic.biases[0][i])
        th.testing.assert_close(values[rows_i], hv @ policy.critic.weights[1][i] + policy.critic.biases[1][i])


def test_mappo_critic_sees_state_and_actor_only_local_obs():
    policy, venv = policy_for("mappo")
    sim = venv.venv.sim
    assert policy.actor.weights[0].shape[1] == sim.obs_dim
    assert policy.critic.weights[0].shape[1] == sim.state_dim
    obs = batch(venv)
    assert obs["state"].shape == (venv.num_envs, sim.state_dim)
    actions, values, _ = policy(obs, deterministic=True)
    other_state = {**obs, "state": obs["state"] + 1.0}
    a2, v2, _ = policy(other_state, deterministic=True)
    th.testing.assert_close(a2, actions)  # the actor ignores the state
    assert not th.allclose(v2, values)
    other_obs = {**obs, "obs": obs["obs"] + 1.0}
    a3, v3, _ = policy(other_obs, deterministic=True)
    th.testing.assert_close(v3, values)  # the critic ignores the local observation
    assert not th.allclose(a3, actions)
    N = sim.n_agents
    th.testing.assert_close(values.view(-1, N), values.view(-1, N)[:, :1].expand(-1, N))  # one value per env


def test_agent_obs_dict_layout_and_terminal_state():
    venv = AgentDictObs(AgentVecEnv("aii", n_envs=3, max_cycles=5), with_state=True)
    venv.seed(0)
    obs = venv.reset()
    N, sim = venv.venv.n_agents, venv.venv.sim
    assert obs["agent"][:, 0].tolist() == list(range(N)) * 3
    np.testing.assert_array_equal(obs["state"][N * 2 + 4], sim.state()[2])
    np.testing.assert_array_equal(obs["obs"].reshape(3, N, -1), sim.observations())
    actions = np.zeros((venv.num_envs, 3), dtype=np.float32)
    for _ in range(4):
        venv.step(actions)
    final_state = sim.state().copy()
    _, _, dones, infos = venv.step(actions)  # the fifth step ends every episode (max_cycles=5)
    assert dones.all()
    term = infos[N + 2]["terminal_observation"]
    assert set(term) == {"obs", "agent", "state"} and term["agent"][0] == 2
    assert not np.array_equal(term["state"], final_state[1])  # the state after the last step, not before
    assert not np.array_equal(term["state"], sim.state()[1])  # nor the new episode's


def test_evaluation_replays_the_training_env_on_the_shared_seeds():
    """Evaluation episode k is the training env's episode of seed EVAL_SEED_BASE + k under the same policy."""
    from cg_envs.rollout import EVAL_SEED_BASE

    venv = AgentDictObs(AgentVecEnv("aii", n_envs=3, max_cycles=60), with_state=True)
    model = make_baseline_model(tiny("mappo", episodes=1), venv)
    summary = evaluate_agents(model, "aii", 3, with_state=True, max_cycles=60)
    again = evaluate_agents(model, "aii", 3, with_state=True, max_cycles=60)
    np.testing.assert_array_equal(summary.returns, again.returns)
    venv.seed(EVAL_SEED_BASE)
    obs = venv.reset()
    N, returns, lengths = 15, np.zeros(3), np.zeros(3, dtype=int)
    done_once = np.zeros(3, dtype=bool)
    t = 0
    while not done_once.all():
        actions, _ = model.predict(obs, deterministic=True)
        obs, rewards, dones, _ = venv.step(actions)
        t += 1
        ended = dones[::N] & ~done_once
        returns += np.where(done_once, 0.0, rewards[::N])
        lengths[ended] = t
        done_once |= dones[::N]
    np.testing.assert_allclose(summary.returns, returns, rtol=1e-6)
    np.testing.assert_array_equal(summary.lengths, lengths)


@pytest.mark.parametrize("method", LEARNING_METHODS)
def test_cli_baseline_tiny_run(method, tmp_path):
    run = tmp_path / method
    proc = cli("baseline", method, "--env", "aii", "--seed", "1", "--episodes", "2", "--run-dir", str(run),
               "--no-progress", *[a for s in TINY for a in ("--set", s)])
    summary = json.loads(proc.stdout.splitlines()[0])
    assert summary["method"] == method and summary["env"] == "aii" and summary["seed"] == 1
    assert summary["episodes"] >= 2
    for name in ("config.json", "progress.csv", "eval.csv", "summary.json", "checkpoints/latest/model.zip"):
        assert (run / name).exists(), name
    progress = rows(run / "progress.csv")
    assert [int(r["update"]) for r in progress] == list(range(1, summary["updates"] + 1))
    # 2 envs x 15 agents x 8 steps per update; env steps count each env step once
    assert int(progress[0]["decisions"]) == 2 * 15 * 8 and int(progress[0]["env_steps"]) == 2 * 8
    assert int(progress[-1]["episodes"]) == summary["episodes"]
    assert len(rows(run / "eval.csv")) == summary["updates"]


def test_hct_baseline_runs_with_destroyed_workers(tmp_path):
    """MAPPO on small HCT long enough for episodes to end (destroyed workers are masked, not crashed on)."""
    run = tmp_path / "hct"
    cfg = load_baseline_config("mappo", "hct", None, [*TINY[:-1], "env_kwargs={max_cycles=12}"], episodes=2)
    summary = train_baseline(cfg, run, progress=False)
    assert summary["episodes"] >= 2 and summary["env_steps"] == summary["updates"] * 2 * 8


def test_baseline_resume_continues_counters(tmp_path):
    run = tmp_path / "run"
    first = train_baseline(tiny("ippo_independent", episodes=2), run, progress=False)
    second = train_baseline(None, run, resume=True, episodes=4, progress=False, method="ippo_independent")
    assert second["updates"] > first["updates"] and second["episodes"] >= 4
    updates = [int(r["update"]) for r in rows(run / "progress.csv")]
    assert updates == list(range(1, second["updates"] + 1))
    again = []
    for name in ("a", "b"):  # resumed twice from copies of the same checkpoint: the same weights
        import shutil

        copy = tmp_path / name
        shutil.copytree(tmp_path / "run", copy)
        train_baseline(None, copy, resume=True, episodes=6, progress=False)
        from cg_agent.ppo import DualClipPPO

        model = DualClipPPO.load(copy / "checkpoints" / "latest" / "model.zip", device="cpu")
        again.append(th.cat([p.detach().flatten() for p in model.policy.parameters()]))
    assert th.equal(again[0], again[1])


@pytest.mark.parametrize("method", ["random", "random_cg", "scripted", "scripted_cg"])
def test_floors_and_ceilings_are_run_directories(method, tmp_path):
    run = tmp_path / method
    proc = cli("baseline", method, "--env", "aii", "--run-dir", str(run), "--set", "eval_episodes=20")
    summary = json.loads(proc.stdout.splitlines()[0])
    assert summary["method"] == method and summary["env_steps"] == 0 and summary["updates"] == 0
    evals = rows(run / "eval.csv")
    assert len(evals) == 1 and int(evals[0]["env_steps"]) == 0
    expected = {"random": 0.0, "random_cg": 0.0, "scripted": 1.0, "scripted_cg": 1.0}[method]
    assert summary["final_eval_success_rate"] == pytest.approx(expected, abs=0.1)
    assert float(evals[0]["eval/success_rate"]) == summary["final_eval_success_rate"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["baseline", "qmix", "--env", "aii"], "invalid choice: 'qmix'"),
        (["baseline", "ippo", "--env", "aii", "--set", "ppo.n_epoch=3", "--episodes", "1"], "unknown config key"),
        (["baseline", "ippo", "--env", "aii"], "give a budget"),
        (["baseline", "ippo", "--env", "aii", "--episodes", "0"], "episodes must be an integer >= 1"),
        (["baseline", "ippo", "--env", "aii", "--episodes", "1", "--set", "env_kwargs={n_hunters=0}"], "n_hunters"),
        (["baseline", "mappo", "--env", "hct", "--resume"], "does not exist"),
        (["baseline", "random", "--env", "aii", "--resume"], "nothing to resume"),
    ],
)
def test_baseline_bad_input_exits_2(args, message, tmp_path):
    if "--resume" in args:
        args = [*args, "--run-dir", str(tmp_path / "missing")]
    proc = cli(*args, check=False)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr, proc.stderr


def test_resume_of_another_method_is_refused(tmp_path):
    run = tmp_path / "run"
    train_baseline(tiny("ippo", episodes=1), run, progress=False)
    proc = cli("baseline", "mappo", "--env", "aii", "--resume", "--run-dir", str(run), check=False)
    assert proc.returncode == 2 and "is a ippo run, not mappo" in proc.stderr


def test_every_method_trains_on_cg_marls_reward():
    """The baseline files carry the env settings of CG-MARL's files, so a comparison differs only in the method."""
    from cg_agent.train_config import load_config

    assert set(LEARNING_METHODS) < set(METHODS)
    for env in ("aii", "hct"):
        cfg = load_baseline_config("ippo", env, None, [], episodes=1)
        assert cfg.env_kwargs == load_config(env).cg.get("env_kwargs", {})


def test_cli_evaluate_and_render_a_baseline_run(tmp_path):
    run = tmp_path / "mappo"
    train_baseline(tiny("mappo", episodes=1), run, progress=False)
    proc = cli("evaluate", str(run), "--episodes", "3", "--checkpoint", "latest")
    out = json.loads(proc.stdout)
    assert out["episodes"] == 3 and out["env"] == "aii"
    from baselines.train import load_baseline_run

    cfg, policy = load_baseline_run(run, "latest")
    expected = evaluate_agents(policy.model, "aii", 3, with_state=True, **cfg.env_kwargs)
    assert out["mean_return"] == pytest.approx(float(expected.returns.mean()))
    gif = tmp_path / "a.gif"
    cli("render", str(run), "--gif", str(gif), "--checkpoint", "latest")
    assert gif.stat().st_size > 0
    proc = cli("dashboard", str(run), "--png", str(tmp_path / "d.png"), check=False)
    assert proc.returncode == 2 and "no Cooperation Graph" in proc.stderr
    floor = tmp_path / "floor"
    cli("baseline", "random", "--env", "aii", "--run-dir", str(floor), "--set", "eval_episodes=2")
    # a floor has no model: evaluating its run evaluates the floor itself again, on the evaluation seeds
    out = json.loads(cli("evaluate", str(floor), "--episodes", "3").stdout)
    assert out["episodes"] == 3 and out["success_rate"] == 0.0 and out["env"] == "aii"
    proc = cli("render", str(tmp_path / "floor"), "--gif", str(tmp_path / "f.gif"))
    assert (tmp_path / "f.gif").stat().st_size > 0
    cg_floor = tmp_path / "cg_floor"
    cli("baseline", "scripted_cg", "--env", "aii", "--run-dir", str(cg_floor), "--set", "eval_episodes=2")
    proc = cli("render", str(cg_floor), "--gif", str(tmp_path / "g.gif"), check=False)
    assert proc.returncode == 2 and "cg-agent view --env aii --controller scripted" in proc.stderr


@pytest.mark.parametrize("banked", [False, True])
def test_discrete_actions_are_a_categorical_over_the_actor_logits(banked):
    """With ``Discrete(n)`` actions (MPE's discrete moves) the actor's outputs are the logits of a categorical,
    per agent bank when banked, and there is no log-std parameter."""
    from gymnasium import spaces

    n_agents, obs_dim = 3, 4
    obs_space = spaces.Dict({"obs": spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32),
                             "agent": spaces.Box(0, n_agents - 1, (1,), np.float32)})
    th.manual_seed(0)
    policy = AgentMLPPolicy(obs_space, spaces.Discrete(5), lambda _: 1e-3, hidden=[8], banked=banked)
    assert not hasattr(policy, "log_std")
    with th.no_grad():  # scale the near-zero action layer up so the logits differ between agents
        for w in policy.actor.weights[-1]:
            w.normal_(0.0, 1.0)
    gen = th.Generator().manual_seed(1)
    obs = {"obs": th.randn(12, obs_dim, generator=gen), "agent": th.arange(12).remainder(n_agents)[:, None].float()}
    actions, values, log_prob = policy(obs)
    assert actions.shape == (12,) and values.shape == (12, 1) and ((0 <= actions) & (actions < 5)).all()
    for i in range(n_agents):
        rows_i = obs["agent"][:, 0] == i
        bank = i if banked else 0
        h = th.tanh(obs["obs"][rows_i] @ policy.actor.weights[0][bank] + policy.actor.biases[0][bank])
        logits = h @ policy.actor.weights[1][bank] + policy.actor.biases[1][bank]
        expected = th.log_softmax(logits, dim=-1).gather(1, actions[rows_i, None]).squeeze(1)
        th.testing.assert_close(log_prob[rows_i], expected)
        th.testing.assert_close(policy(obs, deterministic=True)[0][rows_i], logits.argmax(dim=-1))
    _, _, entropy = policy.evaluate_actions(obs, actions)
    assert entropy.shape == (12,) and (entropy > 0).all()
    with pytest.raises(ValueError, match="Box or Discrete"):
        AgentMLPPolicy(obs_space, spaces.MultiDiscrete([2, 2]), lambda _: 1e-3, hidden=[8])
