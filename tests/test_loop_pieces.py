"""The training loop's pieces one by one, and the loop over a stand-in model (no torch training, fast).

The stand-in plays SB3's part in ``learn``: it calls the callback once per VecEnv step with ``dones`` and
``infos``, stops when the callback returns False (SB3 then skips the update), and logs a ``train/`` value.
"""

from __future__ import annotations

import json
import signal
from collections import deque
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from gymnasium.utils import seeding

from cg_agent.loop import Job, StopSignals, TrainingInterrupted, fresh_state, run_loop
from cg_agent.loop_eval import evaluate_update
from cg_agent.loop_progress import progress_postfix
from cg_agent.loop_records import RunRecords
from cg_agent.loop_schedule import Budget, Every
from cg_agent.run_dir import EVAL_COLUMNS, PROGRESS_COLUMNS, CSVLog, load_state
from cg_agent.train_config import PPOConfig
from cg_envs import get_entry
from cg_envs.core.vec_seeding import seed_for_reset
from tests.helpers import rows


class StandInModel:
    """Enough of an SB3 on-policy algorithm for the loop: ``B`` slots, ``n_steps`` per rollout.

    Every slot finishes an episode at every ``episode_len``-th step of the run; odd-numbered slots succeed.
    ``stop_at`` (``(StopSignals, step)``) sets SIGINT before that step of the run, as a user's Ctrl-C would;
    ``stop_in_update`` (``(StopSignals, update)``) sets it after that update's rollout, before its gradient steps,
    and the stand-in then abandons the update as ``DualClipPPO.train`` does (asking ``stop_requested``).
    """

    def __init__(self, n_slots: int = 3, n_steps: int = 4, episode_len: int = 4, stop_at=None,
                 stop_in_update=None) -> None:
        self.n_slots, self.n_steps, self.episode_len, self.stop_at = n_slots, n_steps, episode_len, stop_at
        self.stop_in_update = stop_in_update
        self.stop_requested = None  # set by the loop while it runs
        self.update_abandoned = False
        self.num_timesteps = self._n_updates = self._episode_num = 0
        self.ep_info_buffer: deque = deque(maxlen=100)
        self.ep_success_buffer: deque = deque(maxlen=100)
        self.steps = 0
        self.rates: list[float] = []  # the step size each update was given (lr_schedule, as SB3's train reads it)
        self.ent_coef = 0.05
        self.ent_coefs: list[float] = []  # the entropy coefficient each update was given (as the loss reads it)

    def set_logger(self, logger) -> None:
        self.logger = logger

    def learn(self, total_timesteps, reset_num_timesteps, callback, progress_bar, log_interval):
        assert total_timesteps == self.n_slots * self.n_steps and not reset_num_timesteps
        self.rates.append(self.lr_schedule(1.0))
        self.ent_coefs.append(self.ent_coef)
        callback.init_callback(self)
        for _ in range(self.n_steps):
            if self.stop_at is not None and self.steps == self.stop_at[1]:
                self.stop_at[0].signum = signal.SIGINT
            self.steps += 1
            self.num_timesteps += self.n_slots
            ended = self.steps % self.episode_len == 0
            dones = np.full(self.n_slots, ended)
            infos = [{"is_success": b % 2 == 1} if ended else {} for b in range(self.n_slots)]
            if ended:
                self.ep_info_buffer.extend({"r": 1.0, "l": self.episode_len} for _ in range(self.n_slots))
            callback.update_locals({"dones": dones, "infos": infos})
            if not callback.on_step():
                return self  # SB3 abandons the rollout: no update
        if self.stop_in_update is not None and self._n_updates + 1 == self.stop_in_update[1]:
            self.stop_in_update[0].signum = signal.SIGINT
        self.update_abandoned = self.stop_requested()  # DualClipPPO.train asks before every gradient step
        if self.update_abandoned:
            return self
        self._n_updates += 1
        self.logger.record("train/loss", 0.5)
        return self

    def save(self, path: Path) -> None:
        Path(path).write_bytes(b"stand-in weights")


def make_job(model: StandInModel, success_rates: list[float]) -> Job:
    """A job over ``model`` whose evaluations return ``success_rates`` in turn."""
    rates = iter(success_rates)
    return Job(
        method="stand_in", model=model, samples_per_update=model.n_slots * model.n_steps,
        env_steps=lambda: model.steps * model.n_slots,
        evaluate=lambda: {"eval/success_rate": next(rates), "eval/return": 1.0, "eval/ep_length": 4.0},
        snapshot=lambda: {"snapshot": True},
    )


def make_cfg(episodes=None, minutes=None, eval_every=3, checkpoint_every=2, ppo=None) -> SimpleNamespace:
    return SimpleNamespace(env="aii", seed=0, episodes=episodes, minutes=minutes, eval_every=eval_every,
                           eval_episodes=5, checkpoint_every=checkpoint_every, ppo=ppo or PPOConfig())


# ------------------------------------------------------------------------------------------------ schedule
def test_budget_is_spent_when_either_limit_is_reached():
    assert not Budget(10, None).spent({"episodes": 9, "wall_seconds": 1e9})
    assert Budget(10, None).spent({"episodes": 10, "wall_seconds": 0.0})
    assert not Budget(None, 2.0).spent({"episodes": 10**9, "wall_seconds": 119.9})
    assert Budget(None, 2.0).spent({"episodes": 0, "wall_seconds": 120.0})
    assert Budget(10, 2.0).spent({"episodes": 3, "wall_seconds": 120.0})
    assert Budget(10, 2.0).spent({"episodes": 10, "wall_seconds": 0.0})
    assert Budget.of(make_cfg(episodes=5, minutes=1.5)) == Budget(5, 1.5)


def test_every_is_due_on_multiples_and_after_the_last_update():
    due = Every(3)
    assert [u for u in range(1, 10) if due.due(u, last=False)] == [3, 6, 9]
    assert due.due(4, last=True)


def test_learning_rate_is_constant_then_linear_then_flat_in_episodes():
    ppo = PPOConfig(learning_rate=1e-3, lr_final=1e-4, lr_decay_start=100, lr_decay_end=400)
    assert [ppo.learning_rate_at(e) for e in (0, 100)] == [1e-3, 1e-3]
    assert ppo.learning_rate_at(250) == pytest.approx(5.5e-4)
    assert [ppo.learning_rate_at(e) for e in (400, 10**6)] == [pytest.approx(1e-4)] * 2
    assert PPOConfig(learning_rate=2e-4).learning_rate_at(10**6) == 2e-4  # no lr_final: constant
    assert "lr_final" not in ppo.algorithm_kwargs() and ppo.algorithm_kwargs()["learning_rate"] == 1e-3


def test_an_evaluation_can_start_the_decay():
    ppo = PPOConfig(learning_rate=1e-3, lr_final=1e-4, lr_decay_start=0, lr_decay_end=300, lr_decay_on_success=0.9)
    history = [{"episodes": 100, "eval/success_rate": 0.5}, {"episodes": 200, "eval/success_rate": 0.95},
               {"episodes": 300, "eval/success_rate": 0.85}]
    assert ppo.decay_origin(history[:1]) is None and ppo.decay_origin(history) == 200  # the first to reach it
    assert ppo.learning_rate_at(10**6, history[:1]) == 1e-3  # not triggered yet: constant, however late
    assert ppo.learning_rate_at(200, history) == 1e-3
    assert ppo.learning_rate_at(350, history) == pytest.approx(5.5e-4)  # 150 of the 300 episodes after 200
    assert ppo.learning_rate_at(500, history) == pytest.approx(1e-4)
    # an offset after the trigger: the decay waits lr_decay_start more episodes
    late = PPOConfig(learning_rate=1e-3, lr_final=1e-4, lr_decay_start=100, lr_decay_end=400, lr_decay_on_success=0.9)
    assert late.learning_rate_at(300, history) == 1e-3 and late.learning_rate_at(450, history) == pytest.approx(5.5e-4)
    assert PPOConfig(learning_rate=1e-3, lr_final=1e-4, lr_decay_end=10).decay_origin(history[:1]) == 0


def test_the_loop_starts_an_evaluation_triggered_decay_after_that_evaluation(tmp_path):
    # 3 episodes per update; evaluations after every update score 0.5, 0.5, 1.0, ...: the third (after 9
    # episodes) triggers, so the updates after 9 and 12 episodes decay over the 6 episodes from 9 on
    model = StandInModel()
    ppo = PPOConfig(learning_rate=1e-3, lr_final=1e-4, lr_decay_start=0, lr_decay_end=6, lr_decay_on_success=1.0)
    run_loop(make_cfg(episodes=18, eval_every=1, ppo=ppo), tmp_path, make_job(model, [0.5, 0.5, 1.0, 0.5, 0.5, 0.5]),
             fresh_state("aii"), resume=False, progress=False)
    assert model.rates == pytest.approx([1e-3, 1e-3, 1e-3, 1e-3, 5.5e-4, 1e-4])  # after 0, 3, ..., 15 episodes


def test_the_entropy_coefficient_follows_the_same_window():
    history = [{"episodes": 100, "eval/success_rate": 0.5}, {"episodes": 200, "eval/success_rate": 0.95}]
    ppo = PPOConfig(ent_coef=0.05, ent_final=0.005, lr_decay_start=0, lr_decay_end=300, lr_decay_on_success=0.9)
    assert ppo.ent_coef_at(10**6, history[:1]) == 0.05  # not triggered yet
    assert ppo.ent_coef_at(350, history) == pytest.approx(0.0275)  # 150 of the 300 episodes after 200
    assert ppo.ent_coef_at(500, history) == pytest.approx(0.005)
    assert ppo.learning_rate_at(500, history) == ppo.learning_rate  # ent_final alone leaves the rate constant
    assert PPOConfig(ent_coef=0.02).ent_coef_at(10**6) == 0.02  # no ent_final: constant
    assert "ent_final" not in ppo.algorithm_kwargs() and ppo.algorithm_kwargs()["ent_coef"] == 0.05
    both = PPOConfig(learning_rate=1e-3, lr_final=1e-4, ent_coef=0.05, ent_final=0.01, lr_decay_start=100,
                     lr_decay_end=400)
    assert (both.learning_rate_at(250), both.ent_coef_at(250)) == (pytest.approx(5.5e-4), pytest.approx(0.03))


def test_the_loop_gives_each_update_the_entropy_coefficient_of_the_episodes_before_it(tmp_path):
    model = StandInModel()
    ppo = PPOConfig(ent_coef=0.05, ent_final=0.01, lr_decay_start=3, lr_decay_end=9)
    run_loop(make_cfg(episodes=15, eval_every=100, ppo=ppo), tmp_path, make_job(model, [0.5]), fresh_state("aii"),
             resume=False, progress=False)
    assert model.ent_coefs == pytest.approx([0.05, 0.05, 0.03, 0.01, 0.01])  # after 0, 3, 6, 9, 12 episodes
    assert model.rates == pytest.approx([ppo.learning_rate] * 5)


def test_the_loop_gives_each_update_the_rate_of_the_episodes_before_it(tmp_path):
    # 3 slots finish an episode every 4 steps = one update: 3 episodes per update
    model = StandInModel()
    ppo = PPOConfig(learning_rate=1e-3, lr_final=1e-4, lr_decay_start=3, lr_decay_end=9)
    run_loop(make_cfg(episodes=15, eval_every=100, ppo=ppo), tmp_path, make_job(model, [0.5]), fresh_state("aii"),
             resume=False, progress=False)
    assert model.rates == pytest.approx([1e-3, 1e-3, 5.5e-4, 1e-4, 1e-4])  # after 0, 3, 6, 9, 12 episodes


# ------------------------------------------------------------------------------------------------ evaluation
def test_best_is_a_strict_improvement_and_the_history_keeps_every_evaluation():
    state = fresh_state("aii")
    found = []
    for update, rate in enumerate([0.0, 0.5, 0.5, 0.75, 0.25], start=1):
        state.update(update=update, episodes=10 * update, env_steps=100 * update)
        result, best = evaluate_update(lambda r=rate: {"eval/success_rate": r}, state)
        assert result == {"eval/success_rate": rate}
        found.append(best)
    assert found == [True, True, False, True, False]  # the first always (best_success starts at -1), a tie never
    assert state["best_success"] == 0.75
    assert [h["update"] for h in state["eval_history"]] == [1, 2, 3, 4, 5]
    assert state["eval_history"][1] == {"update": 2, "episodes": 20, "env_steps": 200, "eval/success_rate": 0.5}


# ------------------------------------------------------------------------------------------------ records
def test_records_drop_the_rows_after_the_checkpoint_on_resume_and_start_fresh_otherwise(tmp_path):
    progress = CSVLog(tmp_path / "progress.csv", PROGRESS_COLUMNS)
    evals = CSVLog(tmp_path / "eval.csv", EVAL_COLUMNS)
    for update in range(1, 6):
        progress.append({"update": update, "episodes": update})
        if update % 2 == 0:
            evals.append({"update": update, "eval/success_rate": 0.5})
    RunRecords(tmp_path, StandInModel(), keep_through_update=3)
    assert [r["update"] for r in rows(tmp_path / "progress.csv")] == ["1", "2", "3"]
    assert [r["update"] for r in rows(tmp_path / "eval.csv")] == ["2"]
    assert (tmp_path / "tb").is_dir()
    RunRecords(tmp_path, StandInModel(), keep_through_update=None)  # a fresh run starts both files empty
    assert rows(tmp_path / "progress.csv") == [] and rows(tmp_path / "eval.csv") == []


# ------------------------------------------------------------------------------------------------ progress bar
def test_progress_postfix_text():
    state = fresh_state("aii")
    assert progress_postfix(state, None) == "upd=0, ep=0, eval=-, fps=-"
    state.update(update=12, episodes=340, eval_history=[{"eval/success_rate": 0.8512}])
    assert progress_postfix(state, 2047.6) == "upd=12, ep=340, eval=0.85, fps=2048"


# ------------------------------------------------------------------------------------------------ the loop
def test_the_loop_stops_at_the_update_that_spends_the_episode_budget(tmp_path):
    # 3 slots finish an episode every 4 steps, one rollout is 4 steps: 3 episodes (1 success) per update
    model = StandInModel()
    summary = run_loop(make_cfg(episodes=10), tmp_path, make_job(model, [0.2, 0.6]), fresh_state("aii"),
                       resume=False, progress=False)
    assert summary["updates"] == 4 and summary["episodes"] == 12  # past the budget, at an update boundary
    assert summary["decisions"] == 4 * 12 and summary["env_steps"] == 4 * 12
    assert summary["final_eval_success_rate"] == 0.6 and summary["best_eval_success_rate"] == 0.6
    assert "interrupted" not in summary
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    progress = rows(tmp_path / "progress.csv")
    assert [r["update"] for r in progress] == ["1", "2", "3", "4"]
    assert list(progress[0])[:len(PROGRESS_COLUMNS)] == PROGRESS_COLUMNS
    assert progress[0]["rollout/success_rate"] == str(1 / 3) and progress[0]["train/loss"] == "0.5"
    assert progress[0]["rollout/ep_rew_mean"] == "1.0" and progress[0]["eval/success_rate"] == ""
    assert [r["update"] for r in rows(tmp_path / "eval.csv")] == ["3", "4"]  # every 3 updates and the last
    assert load_state(tmp_path, "latest")[1]["update"] == 4
    best = load_state(tmp_path, "best")[1]
    assert best["update"] == 4 and best["snapshot"] is True and best["sb3"]["n_updates"] == 4
    assert (tmp_path / "eval_curve.png").is_file()


def test_a_signal_mid_rollout_keeps_the_last_update_and_resume_redoes_what_followed(tmp_path):
    stop = StopSignals(tmp_path)  # not entered: the stand-in sets the signal itself
    model = StandInModel(stop_at=(stop, 6))  # during the second rollout (steps 4..7)
    with pytest.raises(TrainingInterrupted) as info:
        run_loop(make_cfg(episodes=30), tmp_path, make_job(model, []), fresh_state("aii"), resume=False,
                 progress=False, stop=stop)
    assert info.value.update == 1 and info.value.exit_status == 130 and not info.value.abandoned
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["interrupted"] == "SIGINT" and summary["updates"] == 1 and summary["episodes"] == 3
    state = load_state(tmp_path, "latest")[1]
    assert (state["update"], state["episodes"], state["successes"], state["decisions"]) == (1, 3, 1, 12)
    assert model._n_updates == 1  # the abandoned rollout made no update

    # a killed run logged update 2 after that checkpoint: resuming redoes it rather than counting it twice
    CSVLog(tmp_path / "progress.csv", PROGRESS_COLUMNS, keep_through_update=1).append({"update": 2})
    CSVLog(tmp_path / "eval.csv", EVAL_COLUMNS, keep_through_update=1).append({"update": 2})
    summary = run_loop(make_cfg(episodes=9), tmp_path, make_job(StandInModel(), [0.5]), state, resume=True,
                       progress=False)
    assert summary["updates"] == 3 and summary["episodes"] == 9 and "interrupted" not in summary
    assert [r["update"] for r in rows(tmp_path / "progress.csv")] == ["1", "2", "3"]
    assert [r["update"] for r in rows(tmp_path / "eval.csv")] == ["3"]


def test_a_signal_before_an_updates_gradient_steps_abandons_it_like_a_rollout(tmp_path):
    stop = StopSignals(tmp_path)
    model = StandInModel(stop_in_update=(stop, 2))
    with pytest.raises(TrainingInterrupted) as info:
        run_loop(make_cfg(episodes=30), tmp_path, make_job(model, []), fresh_state("aii"), resume=False,
                 progress=False, stop=stop)
    assert info.value.update == 1 and model._n_updates == 1 and model.update_abandoned
    assert [r["update"] for r in rows(tmp_path / "progress.csv")] == ["1"]
    state = load_state(tmp_path, "latest")[1]
    assert (state["update"], state["episodes"], state["decisions"]) == (1, 3, 12)  # the second rollout dropped


def test_a_signal_during_an_update_skips_its_evaluation_but_keeps_the_update(tmp_path):
    stop = StopSignals(tmp_path)
    model = StandInModel()
    job = make_job(model, [])
    learn = model.learn

    def learn_then_signal(**kwargs):
        out = learn(**kwargs)
        if model._n_updates == 3:
            stop.signum = signal.SIGTERM  # arrives during the third update's last gradient step: it is kept
        return out

    def evaluate():
        raise AssertionError("evaluated after a stop request")  # update 3 is due (eval_every=3) but skipped

    model.learn, job.evaluate = learn_then_signal, evaluate
    with pytest.raises(TrainingInterrupted) as info:
        run_loop(make_cfg(episodes=30), tmp_path, job, fresh_state("aii"), resume=False, progress=False, stop=stop)
    assert info.value.update == 3 and info.value.exit_status == 143
    assert [r["update"] for r in rows(tmp_path / "progress.csv")] == ["1", "2", "3"]
    assert rows(tmp_path / "eval.csv") == []
    assert load_state(tmp_path, "latest")[1]["update"] == 3
    assert json.loads((tmp_path / "summary.json").read_text())["interrupted"] == "SIGTERM"


def test_the_episode_counter_counts_an_episode_once_over_its_slots(tmp_path):
    # 2 envs of 3 agent slots each: an episode ends in all 3 slots of its env at once
    model = StandInModel(n_slots=6)
    job = make_job(model, [1.0])
    job.slots_per_episode = 3
    summary = run_loop(make_cfg(episodes=2), tmp_path, job, fresh_state("aii"), resume=False, progress=False)
    assert summary["updates"] == 1 and summary["episodes"] == 2 and summary["decisions"] == 24
    state = load_state(tmp_path, "latest")[1]
    assert state["successes"] == 1  # env 0 (slot 0) fails, env 1 (slot 3) succeeds


# ------------------------------------------------------------------------------------------------ seeding
def _rng_states(sim) -> list:
    return [rng.bit_generator.state for rng in sim.rngs]


def _expected(seeds) -> list:
    return [seeding.np_random(s)[0].bit_generator.state for s in seeds]


@pytest.fixture
def sim():
    entry = get_entry("aii")
    return entry.load_sim_cls()(entry.load_config_cls()(), n_envs=2)


def test_vec_env_seed_gives_env_b_the_seed_s_plus_b_whatever_its_slots(sim):
    seed_for_reset(sim, [7, 8, 9, 10, 11, 12], slots_per_env=3)  # VecEnv.seed(7) over 3 slots per env
    assert _rng_states(sim) == _expected([7, 8])
    seed_for_reset(sim, [4, 5])
    assert _rng_states(sim) == _expected([4, 5])


def test_seeds_set_by_hand_give_env_b_its_first_slots_seed_and_none_keeps_a_generator(sim):
    seed_for_reset(sim, [3, 99, 98, 5, 97, 96], slots_per_env=3)
    assert _rng_states(sim) == _expected([3, 5])
    before = _rng_states(sim)
    seed_for_reset(sim, [None] * 6, slots_per_env=3)
    assert _rng_states(sim) == before
    seed_for_reset(sim, [None, None, None, 11, None, None], slots_per_env=3)
    assert _rng_states(sim) == [before[0], *_expected([11])]


def test_a_bad_seed_is_refused_before_any_generator_changes(sim):
    seed_for_reset(sim, [1, 2])
    before = _rng_states(sim)
    with pytest.raises(ValueError, match="seed"):
        seed_for_reset(sim, [5, -1])
    with pytest.raises(ValueError, match="one seed per slot"):
        seed_for_reset(sim, [5, 6, 7], slots_per_env=1)
    assert _rng_states(sim) == before
