"""Behaviour of the batched HCT core: rules checked exactly on hand-built states, plus a scripted episode."""

from __future__ import annotations

import numpy as np
import pytest

from cg_envs.core.hct_sim import HCTConfig, HCTSim, layout_points, random_composition

FAR = 50.0  # parking coordinate: workers placed here never meet a cargo


def small_sim(n_envs: int = 1, **kwargs) -> HCTSim:
    """N=10 workers, C=2 cargos (obs_dim 59), reset with seed 0."""
    cfg = HCTConfig.from_kwargs(**{"n_workers": 10, "n_cargos": 2, **kwargs})
    sim = HCTSim(cfg, n_envs=n_envs)
    sim.reset(seed=0)
    return sim


def stage(sim: HCTSim, cargos, dests, weights) -> None:
    """Overwrite slot 0 with a hand-built scene: every worker parked far apart, free, at rest."""
    N = sim.n_agents
    sim.worker_pos[0] = 0.0
    sim.worker_pos[0, :, 0] = FAR + 10.0 * np.arange(N)
    sim.worker_pos[0, :, 1] = FAR
    sim.worker_vel[0] = 0.0
    sim.attached_to[0] = -1
    sim.cargo_pos[0] = cargos
    sim.dest_pos[0] = dests
    sim.cargo_weight[0] = weights
    sim.cargo_count[0] = 0


def attach(sim: HCTSim, workers, cargo: int) -> None:
    """Attach workers to a cargo by hand (snapped onto it, at rest)."""
    for i in workers:
        sim.attached_to[0, i] = cargo
        sim.worker_pos[0, i] = sim.cargo_pos[0, cargo]
        sim.worker_vel[0, i] = 0.0
    sim.cargo_count[0, cargo] += len(workers)


def zeros(sim: HCTSim) -> np.ndarray:
    return np.zeros((sim.n_envs, sim.n_agents, sim.act_dim))


# --------------------------------------------------------------------------------------------- config
def test_default_sizes():
    cfg = HCTConfig()
    assert (cfg.total_weight, cfg.base_weight, cfg.obs_dim, cfg.state_dim) == (40, 4, 237, 491)
    sim = HCTSim(cfg)
    assert (sim.n_agents, sim.act_dim, sim.obs_dim, sim.state_dim, sim.max_cycles) == (50, 2, 237, 491, 150)
    assert sim.obs_offsets == {"own_pos": 0, "own_vel": 2, "attached": 4, "time": 8, "cargos": 9,
                               "destinations": 33, "others": 41}
    assert HCTConfig(dim=3).obs_dim == 3 + 3 + 4 + 1 + 4 * 7 + 4 * 3 + 49 * 5


def test_unknown_key_is_rejected():
    with pytest.raises(ValueError, match="n_worker"):
        HCTConfig.from_kwargs(n_worker=10)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"n_workers": 0}, "n_workers"),
        ({"n_cargos": 1.5}, "n_cargos"),
        ({"dim": 4}, "dim"),
        ({"dim": True}, "dim"),
        ({"max_cycles": -3}, "max_cycles"),
        ({"weight_fraction": 0.0}, "weight_fraction"),
        ({"weight_fraction": 1.2}, "weight_fraction"),
        ({"attach_radius": 0.0}, "attach_radius"),
        ({"deliver_radius": float("nan")}, "deliver_radius"),
        ({"damping": 1.5}, "damping"),
        ({"mass": -1.0}, "mass"),
        ({"success_reward": float("inf")}, "success_reward"),
        ({"n_workers": 9, "n_cargos": 4}, "weight_fraction"),  # W = 7 < 2.5 * 4: base weight 0
    ],
)
def test_out_of_range_values_raise(kwargs, field):
    with pytest.raises(ValueError, match=field):
        HCTConfig.from_kwargs(**kwargs)


# --------------------------------------------------------------------------------------------- reset
def test_weights_sum_to_w_and_respect_the_base():
    cfg = HCTConfig()
    sim = HCTSim(cfg, n_envs=200)
    sim.reset(seed=3)
    assert sim.cargo_weight.dtype == np.int64
    assert (sim.cargo_weight.sum(1) == 40).all()
    assert sim.cargo_weight.min() >= 4 and sim.cargo_weight.max() <= 28
    assert len(np.unique(sim.cargo_weight)) > 10  # the composition is random


def test_composition_is_uniform():
    # 2 stars into 3 parts: 6 weak compositions, each with probability 1/6
    rng = np.random.default_rng(0)
    draws = np.array([random_composition(2, 3, rng) for _ in range(3000)])
    assert (draws.sum(1) == 2).all() and (draws >= 0).all()
    _, counts = np.unique(draws, axis=0, return_counts=True)
    assert len(counts) == 6 and counts.min() > 420 and counts.max() < 580  # expected 500, sd ~20
    assert random_composition(0, 1, rng).tolist() == [0]
    assert random_composition(5, 1, rng).tolist() == [5]


def test_layout_points_on_the_circle_and_distinct():
    sim = HCTSim(HCTConfig(), n_envs=16)
    sim.reset(seed=11)
    points = layout_points(4, 1.3, 2)
    for b in range(16):
        used = np.concatenate([sim.cargo_pos[b], sim.dest_pos[b]])
        np.testing.assert_allclose(np.linalg.norm(used, axis=1), 1.3)
        index = [int(np.flatnonzero(np.all(np.isclose(points, p), axis=1))[0]) for p in used]
        assert len(set(index)) == 8  # 8 of the 9 points, all different
    angles = np.arctan2(points[:, 1], points[:, 0]) % (2 * np.pi)
    np.testing.assert_allclose(angles, 2 * np.pi * np.arange(9) / 9)  # no random phase
    assert not np.array_equal(sim.cargo_pos[0], sim.cargo_pos[1])  # shuffled per episode


def test_workers_start_on_a_centred_grid_at_rest():
    sim = HCTSim(HCTConfig(), n_envs=2)
    sim.reset(seed=0)
    pos = sim.worker_pos[0]
    np.testing.assert_allclose(pos.min(0) + pos.max(0), 0.0, atol=1e-12)  # bounding box centred
    np.testing.assert_allclose(pos[1] - pos[0], [0.1, 0.0])  # 8 columns (ceil(sqrt(50))), row-major
    np.testing.assert_allclose(pos[8] - pos[0], [0.0, 0.1])
    np.testing.assert_allclose(pos[49] - pos[0], [0.1, 0.6])
    np.testing.assert_array_equal(sim.worker_pos[1], pos)  # deterministic
    assert (sim.worker_vel == 0).all() and (sim.attached_to == -1).all() and sim.alive.all()
    assert (sim.cargo_count == 0).all() and not sim.cargo_started.any() and not sim.cargo_delivered.any()


def test_dim3_layout_and_grid():
    sim = HCTSim(HCTConfig(dim=3, n_workers=27), n_envs=1)
    sim.reset(seed=0)
    assert sim.worker_pos.shape == (1, 27, 3)
    np.testing.assert_allclose(sim.worker_pos[0].min(0), [-0.1, -0.1, -0.1])  # a 3 x 3 x 3 cube
    np.testing.assert_allclose(sim.worker_pos[0, 26], [0.1, 0.1, 0.1])
    assert (sim.cargo_pos[0, :, 2] == 0).all() and (sim.dest_pos[0, :, 2] == 0).all()
    assert sim.observations().shape == (1, 27, sim.obs_dim)


# --------------------------------------------------------------------------------------------- seeding
def test_same_seed_same_episode_and_slot_b_replays_seed_plus_b():
    batch = small_sim(n_envs=3)
    batch.reset(seed=7)
    singles = [small_sim() for _ in range(3)]
    for b, single in enumerate(singles):
        single.reset(seed=7 + b)
    rng = np.random.default_rng(1)
    for _ in range(2):  # two episodes
        for b, single in enumerate(singles):
            np.testing.assert_array_equal(batch.cargo_pos[b], single.cargo_pos[0])
            np.testing.assert_array_equal(batch.dest_pos[b], single.dest_pos[0])
            np.testing.assert_array_equal(batch.cargo_weight[b], single.cargo_weight[0])
        for _ in range(3):
            actions = rng.uniform(-1, 1, (3, 10, 2))
            batch.step(actions)
            for b, single in enumerate(singles):
                single.step(actions[b : b + 1])
                np.testing.assert_array_equal(batch.observations()[b], single.observations()[0])
        batch.reset_slots(np.arange(3))  # the generators continue: episode 2 must match too
        for single in singles:
            single.reset_slots(np.array([0]))
    first, again = small_sim(n_envs=3), small_sim(n_envs=3)
    first.reset(seed=7)
    again.reset(seed=7)
    np.testing.assert_array_equal(again.cargo_pos, first.cargo_pos)
    np.testing.assert_array_equal(again.dest_pos, first.dest_pos)
    np.testing.assert_array_equal(again.cargo_weight, first.cargo_weight)
    other = small_sim(n_envs=3)
    other.reset(seed=8)
    assert not np.array_equal(other.cargo_pos, first.cargo_pos)


def test_stepping_a_subset_equals_stepping_those_slots():
    full, part = HCTSim(HCTConfig(), n_envs=4), HCTSim(HCTConfig(), n_envs=4)
    full.reset(seed=3)
    part.reset(seed=3)
    group = weight_groups_in_index_order(full)
    slots = np.array([1, 3])
    for _ in range(60):  # long enough for deliveries (destroyed workers) in both slots
        actions = scripted_actions(full, group)
        full.step(actions)
        sub = part.subset(slots)
        sub.step(actions[slots])
        np.testing.assert_array_equal(sub.observations(), full.observations()[slots])
        part.write_back(sub, slots)
    assert not full.alive[slots].all()
    for name in HCTSim.slot_arrays:
        np.testing.assert_array_equal(getattr(part, name)[slots], getattr(full, name)[slots], err_msg=name)
    np.testing.assert_array_equal(part.observations()[slots], full.observations()[slots])
    fresh = HCTSim(HCTConfig(), n_envs=4)
    fresh.reset(seed=3)
    np.testing.assert_array_equal(part.worker_pos[[0, 2]], fresh.worker_pos[[0, 2]])  # others untouched
    assert (part.t[[0, 2]] == 0).all() and part.alive[[0, 2]].all()


# --------------------------------------------------------------------------------------------- attaching
def test_attach_radius_is_inclusive_and_nothing_beyond():
    sim = small_sim()
    stage(sim, cargos=[[0.0, 0.0], [FAR, -FAR]], dests=[[-1.0, 0.0], [-FAR, -FAR]], weights=[5, 5])
    sim.worker_pos[0, 0] = [0.07, 0.0]  # exactly on the radius
    sim.worker_pos[0, 1] = [0.0, -0.0701]  # just beyond
    sim.worker_pos[0, 2] = [-0.05, 0.05]  # 0.0707 away: beyond
    sim.step(zeros(sim))
    assert sim.attached_to[0].tolist() == [0] + [-1] * 9
    assert sim.cargo_count[0].tolist() == [1, 0]
    np.testing.assert_array_equal(sim.worker_pos[0, 0], [0.0, 0.0])  # snapped onto the cargo
    np.testing.assert_array_equal(sim.worker_pos[0, 1], [0.0, -0.0701])


def test_seat_competition_lowest_index_wins_and_nearest_cargo_is_taken():
    sim = small_sim()
    stage(sim, cargos=[[0.0, 0.0], [0.1, 0.0]], dests=[[-1.0, 0.0], [1.0, 1.0]], weights=[3, 4])
    attach(sim, [9], cargo=0)  # cargo 0: 2 seats left
    sim.worker_pos[0, 7] = [0.0, 0.03]
    sim.worker_pos[0, 2] = [0.0, -0.03]
    sim.worker_pos[0, 5] = [-0.03, 0.0]
    sim.worker_pos[0, 3] = [0.06, 0.0]  # in reach of both; cargo 1 (0.04) is nearer than cargo 0 (0.06)
    sim.step(zeros(sim))
    assert sim.attached_to[0].tolist() == [-1, -1, 0, 1, -1, 0, -1, -1, -1, 0]
    assert sim.cargo_count[0].tolist() == [3, 1]
    sim.step(zeros(sim))  # the loser does not take a seat of a full cargo
    assert sim.attached_to[0, 7] == -1 and sim.cargo_count[0].tolist() == [3, 1]


def test_no_attachment_to_a_delivered_cargo():
    sim = small_sim()
    stage(sim, cargos=[[0.0, 0.0], [FAR, -FAR]], dests=[[1.0, 0.0], [-FAR, -FAR]], weights=[3, 3])
    sim.cargo_delivered[0, 0] = True
    sim.worker_pos[0, 4] = [0.01, 0.0]
    sim.step(zeros(sim))
    assert sim.attached_to[0, 4] == -1


# --------------------------------------------------------------------------------------------- carrying
def test_cargo_moves_only_when_full_and_pays_its_start_reward_once():
    sim = small_sim()
    stage(sim, cargos=[[0.0, 0.0], [FAR, -FAR]], dests=[[-1.0, 1.0], [-FAR, -FAR]], weights=[3, 2])
    attach(sim, [0, 1], cargo=0)  # weight - 1 attached
    actions = zeros(sim)
    actions[0, 0] = [10.0, 0.0]  # clipped to (1, 0) before averaging
    actions[0, 1] = [0.0, 1.0]
    actions[0, 2] = [0.0, 1.0]
    result = sim.step(actions)
    assert result.reward[0] == 0.0 and (sim.cargo_pos[0, 0] == 0).all()  # one short: does not move

    sim.worker_pos[0, 2] = [0.02, 0.0]  # the third worker arrives and attaches this step
    sim.worker_vel[0, 2] = 0.0
    actions[0, 2] = 0.0
    result = sim.step(actions)
    assert sim.attached_to[0, 2] == 0 and bool(sim.moving[0, 0])
    assert result.reward[0] == 0.0 and (sim.cargo_pos[0, 0] == 0).all()  # full now, moves next step

    actions[0, 2] = [0.0, -1.0]  # mean of clipped actions (1, 0), (0, 1), (0, -1) = (1/3, 0): along +x
    result = sim.step(actions)
    assert result.reward[0] == pytest.approx(0.1)
    np.testing.assert_allclose(sim.cargo_pos[0, 0], [0.05, 0.0], atol=1e-15)
    np.testing.assert_allclose(sim.cargo_vel[0, 0], [0.5, 0.0])
    np.testing.assert_array_equal(sim.worker_pos[0, :3], np.repeat(sim.cargo_pos[0, :1], 3, axis=0))
    np.testing.assert_allclose(sim.worker_vel[0, :3], [[0.5, 0.0]] * 3)

    actions[0, 2] = [0.0, 1.0]  # mean (1/3, 2/3): the cargo heads along unit (1, 2), exactly 0.05
    start = sim.cargo_pos[0, 0].copy()
    result = sim.step(actions)
    assert result.reward[0] == 0.0  # the start reward is paid once
    np.testing.assert_allclose(sim.cargo_pos[0, 0] - start, 0.05 * np.array([1.0, 2.0]) / np.sqrt(5.0))
    assert sim.cargo_started[0].tolist() == [True, False]


def test_zero_mean_direction_does_not_move_but_still_starts():
    sim = small_sim()
    stage(sim, cargos=[[0.0, 0.0], [FAR, -FAR]], dests=[[-1.0, 1.0], [-FAR, -FAR]], weights=[2, 2])
    attach(sim, [0, 1], cargo=0)
    actions = zeros(sim)
    actions[0, 0] = [1.0, 0.0]
    actions[0, 1] = [-1.0, 0.0]
    result = sim.step(actions)
    assert result.reward[0] == pytest.approx(0.1) and sim.cargo_started[0, 0]
    assert (sim.cargo_pos[0, 0] == 0).all() and (sim.worker_pos[0, :2] == 0).all()


def test_delivery_pays_and_destroys_exactly_the_carriers():
    sim = small_sim()
    stage(sim, cargos=[[0.0, 0.0], [FAR, -FAR]], dests=[[0.15, 0.0], [-FAR, -FAR]], weights=[2, 2])
    attach(sim, [3, 6], cargo=0)
    actions = zeros(sim)
    actions[0, [3, 6]] = [1.0, 0.0]
    result = sim.step(actions)  # moves to 0.05: still 0.10 from its destination
    assert result.reward[0] == pytest.approx(0.1) and not sim.cargo_delivered[0, 0]
    result = sim.step(actions)  # 0.10: within 0.07 of 0.15
    assert result.reward[0] == pytest.approx(0.1) and sim.cargo_delivered[0].tolist() == [True, False]
    assert not result.terminated[0]  # the other cargo is still out
    assert np.flatnonzero(~sim.alive[0]).tolist() == [3, 6]
    where = sim.worker_pos[0].copy()
    np.testing.assert_allclose(where[3], [0.1, 0.0])
    actions[0] = [1.0, 1.0]  # everybody pushes: the destroyed ones are ignored
    sim.step(actions)
    np.testing.assert_array_equal(sim.worker_pos[0, [3, 6]], where[[3, 6]])
    assert (sim.worker_vel[0, [3, 6]] == 0).all() and (sim.cargo_pos[0, 0] == [0.1, 0.0]).all()
    assert (sim.worker_pos[0, 0] != where[0]).all()  # a live free worker moved


def test_worker_joining_another_cargo_in_a_delivery_step_survives():
    sim = small_sim()
    stage(sim, cargos=[[0.0, 0.0], [1.0, 0.0]], dests=[[0.0, 0.1], [-FAR, -FAR]], weights=[2, 3])
    attach(sim, [0, 1], cargo=0)
    sim.worker_pos[0, 5] = [1.0, 0.03]  # joins cargo 1 in the step that delivers cargo 0
    actions = zeros(sim)
    actions[0, [0, 1]] = [0.0, 1.0]
    result = sim.step(actions)
    assert result.reward[0] == pytest.approx(0.2)  # start and delivery of cargo 0
    assert sim.attached_to[0, 5] == 1 and sim.alive[0, 5]
    assert np.flatnonzero(~sim.alive[0]).tolist() == [0, 1]


# --------------------------------------------------------------------------------------------- episodes
def scripted_actions(sim: HCTSim, group: np.ndarray) -> np.ndarray:
    """Workers head for their group's cargo; carriers pull it straight at its destination."""
    rows = np.arange(sim.n_envs)[:, None]
    cargo = np.where(sim.attached_to >= 0, sim.attached_to, np.maximum(group, 0))
    carrying = (sim.attached_to >= 0)[..., None]
    target = np.where(carrying, sim.dest_pos[rows, cargo], sim.cargo_pos[rows, cargo])
    origin = np.where(carrying, sim.cargo_pos[rows, cargo], sim.worker_pos)
    step = target - origin
    u = step / np.maximum(np.linalg.norm(step, axis=-1, keepdims=True), 1e-12)
    u[group < 0] = 0.0
    return u


def weight_groups_in_index_order(sim: HCTSim) -> np.ndarray:
    """Cargo of every worker: consecutive index ranges sized to the weights; -1 for the spare workers."""
    edges = np.cumsum(sim.cargo_weight, axis=1)  # (B, C)
    idx = np.arange(sim.n_agents)[None, :, None]
    group = (idx >= edges[:, None, :]).sum(-1)
    return np.where(group < sim.config.n_cargos, group, -1)


def test_perfect_episodes_return_exactly_1_8_with_success():
    sim = HCTSim(HCTConfig(), n_envs=3)
    sim.reset(seed=5)
    group = weight_groups_in_index_order(sim)
    returns, last, length = np.zeros(3), np.zeros(3), np.zeros(3, dtype=int)
    success, finished = np.zeros(3, dtype=bool), np.zeros(3, dtype=bool)
    for _ in range(150):
        result = sim.step(scripted_actions(sim, group))
        live = ~finished
        returns += result.reward * live
        last = np.where(live, result.reward, last)
        length += live
        success |= result.success & live
        finished |= result.terminated
        if finished.all():
            break
        sim.reset_slots(result.terminated)  # later episodes of finished slots are not counted
        group[result.terminated] = weight_groups_in_index_order(sim)[result.terminated]
    assert finished.all() and success.all() and (length < 150).all()
    np.testing.assert_allclose(returns, 1.8, atol=1e-12)
    np.testing.assert_allclose(last, 1.1, atol=1e-12)  # the last delivery and the success bonus


def test_single_episode_success_flag_and_dead_end_state():
    sim = HCTSim(HCTConfig(), n_envs=1)
    sim.reset(seed=2)
    group = weight_groups_in_index_order(sim)
    total = 0.0
    for _ in range(150):
        result = sim.step(scripted_actions(sim, group))
        total += result.reward[0]
        if result.terminated[0]:
            break
    assert result.terminated[0] and result.success[0] and sim.done[0]
    assert total == pytest.approx(1.8, abs=1e-12)
    assert sim.cargo_delivered.all() and int((~sim.alive).sum()) == 40  # every carrier destroyed
    with pytest.raises(RuntimeError):
        sim.step(np.zeros((1, 50, 2)))


def test_time_out_fails_at_max_cycles():
    sim = HCTSim(HCTConfig(max_cycles=5), n_envs=2)
    sim.reset(seed=0)
    for t in range(1, 6):
        result = sim.step(np.zeros((2, 50, 2)))
        assert (result.reward == 0).all() and not result.success.any()
        assert result.terminated.all() == (t == 5)


# --------------------------------------------------------------------------------------------- views
def test_observation_shape_dtype_new_array_and_hand_checked_entries():
    sim = small_sim(n_envs=2)
    obs = sim.observations()
    assert obs.shape == (2, 10, 59) and obs.dtype == np.float32
    assert sim.observations() is not obs
    row, pos = obs[1, 0], sim.worker_pos[1]
    np.testing.assert_allclose(row[0:2], pos[0], rtol=1e-6)
    assert (row[2:7] == 0).all()  # velocity, one-hot, time fraction 0
    w = sim.cargo_weight[1]
    for c in range(2):
        rec = row[7 + 6 * c : 13 + 6 * c]
        np.testing.assert_allclose(rec[:2], sim.cargo_pos[1, c] - pos[0], atol=1e-6)
        np.testing.assert_allclose(rec[2:], [w[c] / 10, w[c] / 10, 0.0, 0.0], rtol=1e-6)
        np.testing.assert_allclose(row[19 + 2 * c : 21 + 2 * c], sim.dest_pos[1, c] - pos[0], atol=1e-6)
    np.testing.assert_allclose(row[23:27], [*(pos[1] - pos[0]), 0.0, 1.0], atol=1e-6)  # other worker 1
    np.testing.assert_allclose(obs[1, 4, 23 + 4 * 4 : 27 + 4 * 4], [*(pos[5] - pos[4]), 0.0, 1.0], atol=1e-6)
    sim.step(np.zeros((2, 10, 2)))
    assert sim.observations()[0, 3, 6] == np.float32(1 / 150)


def reference_observation(sim: HCTSim, b: int, i: int) -> np.ndarray:
    """Worker i's observation in slot b, written entry by entry from the table in the module docstring."""
    N, C = sim.n_agents, sim.config.n_cargos
    if not sim.alive[b, i]:
        return np.zeros(sim.obs_dim)
    me = sim.worker_pos[b, i]
    row = [*me, *sim.worker_vel[b, i], *(sim.attached_to[b, i] == np.arange(C)), sim.t[b] / sim.max_cycles]
    for c in range(C):
        weight, count, delivered = sim.cargo_weight[b, c], sim.cargo_count[b, c], sim.cargo_delivered[b, c]
        row += [*(sim.cargo_pos[b, c] - me), weight / N, (weight - count) / N, count == weight and not delivered,
                delivered]
    for c in range(C):
        row += [*(sim.dest_pos[b, c] - me)]
    for j in range(N):
        if j != i:
            alive = sim.alive[b, j]
            rel = sim.worker_pos[b, j] - me if alive else np.zeros(sim.act_dim)
            row += [*rel, alive and sim.attached_to[b, j] >= 0, alive]
    return np.array(row, dtype=np.float64)


@pytest.mark.parametrize("dim", [2, 3])
def test_observations_match_an_entry_by_entry_reference_over_episodes(dim):
    sim = small_sim(n_envs=3, dim=dim)
    sim.reset(seed=4)
    group = weight_groups_in_index_order(sim)
    checked_dead = False
    for t in range(120):
        actions = scripted_actions(sim, group)
        actions[1] = np.random.default_rng(t).uniform(-1, 1, actions[1].shape)  # slot 1 acts at random
        result = sim.step(actions)
        if result.terminated.any():
            sim.reset_slots(result.terminated)  # the index tables must follow the resets
            group[result.terminated] = weight_groups_in_index_order(sim)[result.terminated]
        obs = sim.observations()
        checked_dead |= not sim.alive.all()
        for b in range(3):
            for i in range(sim.n_agents):
                np.testing.assert_allclose(obs[b, i], reference_observation(sim, b, i), atol=1e-6)
    assert checked_dead


def test_destroyed_workers_look_different_from_free_ones():
    sim = small_sim()
    stage(sim, cargos=[[0.0, 0.0], [1.0, 0.0]], dests=[[0.0, 0.05], [-FAR, -FAR]], weights=[2, 3])
    attach(sim, [1, 2], cargo=0)  # delivered on the next step: 1 and 2 die at (0, 0.05)
    attach(sim, [4], cargo=1)
    actions = zeros(sim)
    actions[0, [1, 2]] = [0.0, 1.0]
    sim.step(actions)
    assert np.flatnonzero(~sim.alive[0]).tolist() == [1, 2]
    sim.worker_pos[0, 0] = sim.worker_pos[0, 1]  # a free worker standing exactly where 1 died
    sim.worker_pos[0, 3] = sim.worker_pos[0, 1]
    obs = sim.observations()[0]
    assert (obs[[1, 2]] == 0).all()  # a destroyed worker's own row is all zeros
    others = obs[0, 23:].reshape(9, 4)  # worker 0 sees 1, 2, 3, ... 9
    np.testing.assert_array_equal(others[0], [0, 0, 0, 0])  # destroyed worker 1
    np.testing.assert_array_equal(others[1], [0, 0, 0, 0])  # destroyed worker 2
    np.testing.assert_array_equal(others[2], [0, 0, 0, 1])  # free live worker 3 on the same spot
    np.testing.assert_array_equal(obs[5, 27:35], np.zeros(8))  # 1 and 2 seen from afar: still zeros
    np.testing.assert_allclose(others[3], [1.0, -0.05, 1, 1], atol=1e-6)  # worker 4 carries cargo 1
    np.testing.assert_array_equal(obs[4, 4:6], [0, 1])  # worker 4's one-hot
    np.testing.assert_allclose(obs[0, 9:13], [0.2, 0.0, 0.0, 1.0])  # cargo 0: weight 2, delivered
    np.testing.assert_allclose(obs[0, 15:19], [0.3, 0.2, 0.0, 0.0])  # cargo 1: 2 seats left


def test_state_table():
    sim = small_sim(n_envs=2)
    stage(sim, cargos=[[0.0, 0.0], [1.0, 0.0]], dests=[[0.5, 0.5], [-1.0, -1.0]], weights=[2, 3])
    attach(sim, [4], cargo=1)
    sim.alive[0, 7] = False
    state = sim.state()
    assert state.shape == (2, 1 + 10 * 7 + 2 * 8 + 4) and state.dtype == np.float32
    workers = state[0, 1:71].reshape(10, 7)
    np.testing.assert_array_equal(workers[4], [1, 0, 0, 0, 0, 1, 1])
    assert (workers[7] == 0).all()
    np.testing.assert_allclose(state[0, 71:87].reshape(2, 8)[1], [1, 0, 0, 0, 0.3, 0.2, 0, 0])
    np.testing.assert_array_equal(state[0, 87:], [0.5, 0.5, -1, -1])


# --------------------------------------------------------------------------------------------- accessors
def test_accessors_match_a_brute_force_reading_of_the_rules():
    import math

    sim = small_sim(n_envs=4, max_cycles=60)
    sim.reset(seed=6)
    group = weight_groups_in_index_order(sim)
    N, C = sim.n_agents, sim.config.n_cargos
    seen = {"won": 0, "lost": 0, "moving": 0, "carrying": 0, "dead": 0}
    for t in range(240):
        actions = scripted_actions(sim, group)
        actions[3] = np.random.default_rng(t).uniform(-1, 1, actions[3].shape)  # slot 3 fails by the clock
        moving_before = sim.moving
        result = sim.step(actions)
        assert (sim.cargo_started[moving_before]).all()  # a cargo flagged moving did move (start paid)
        to, alive = sim.attached_to.tolist(), sim.alive.tolist()  # plain Python values: fast loops
        weight, count = sim.cargo_weight.tolist(), sim.cargo_count.tolist()
        delivered = sim.cargo_delivered.tolist()
        cargo, dest, wpos = sim.cargo_pos.tolist(), sim.dest_pos.tolist(), sim.worker_pos.tolist()
        attached, carrying, free = sim.attached.tolist(), sim.carrying.tolist(), sim.free.tolist()
        onehot, moving, seats = sim.attached_onehot.tolist(), sim.moving.tolist(), sim.seats_left.tolist()
        features, to_dest, dist = sim.cargo_features.tolist(), sim.cargo_to_dest.tolist(), sim.cargo_dest_dist
        won, lost = sim.won.tolist(), sim.lost.tolist()
        for b in range(sim.n_envs):
            for i in range(N):
                assert attached[b][i] == (to[b][i] >= 0), (t, b, i)
                assert carrying[b][i] == (alive[b][i] and to[b][i] >= 0), (t, b, i)
                assert free[b][i] == (alive[b][i] and to[b][i] < 0), (t, b, i)
                assert onehot[b][i] == [to[b][i] == c for c in range(C)], (t, b, i)
                if carrying[b][i]:  # a carrier sits on its cargo (snapped on when it attaches and as it moves)
                    assert wpos[b][i] == cargo[b][to[b][i]], (t, b, i)
            for c in range(C):
                w, n, d = weight[b][c], count[b][c], delivered[b][c]
                assert moving[b][c] == (n == w and not d) and seats[b][c] == w - n, (t, b, c)
                assert features[b][c] == [w / N, (w - n) / N, float(n == w and not d), float(d)], (t, b, c)
                assert to_dest[b][c] == [q - p for p, q in zip(cargo[b][c], dest[b][c], strict=True)], (t, b, c)
                assert dist[b, c] == pytest.approx(math.dist(cargo[b][c], dest[b][c]), rel=1e-12), (t, b, c)
            assert won[b] == all(delivered[b]) and lost[b] == (not won[b] and sim.t[b] >= sim.max_cycles), (t, b)
            # and they agree with what the step reported for this slot
            assert won[b] == bool(result.success[b]) and lost[b] == bool(result.terminated[b] & ~result.success[b])
            seen["won"] += won[b]
            seen["lost"] += lost[b]
        seen["moving"] += int(sim.moving.sum())
        seen["carrying"] += int(sim.carrying.sum())
        seen["dead"] += int((~sim.alive).sum())
        if result.terminated.any():
            sim.reset_slots(result.terminated)
            group[result.terminated] = weight_groups_in_index_order(sim)[result.terminated]
    assert min(seen.values()) > 0, seen  # wins, time-outs, moving cargos, carriers and destroyed workers seen


def test_agent_pos_and_vel_are_the_workers():
    sim = small_sim(n_envs=2, dim=3)
    assert sim.agent_pos.shape == sim.agent_vel.shape == (2, 10, 3)
    assert sim.agent_pos is sim.worker_pos and sim.agent_vel is sim.worker_vel
    sim.agent_vel[1, 2] = [0.1, 0.2, 0.3]  # the worker arrays themselves: writing through them changes the sim
    np.testing.assert_array_equal(sim.worker_vel[1, 2], [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(sim.subset(np.array([1])).agent_vel[0, 2], [0.1, 0.2, 0.3])


def test_a_destroyed_worker_stays_attached_but_is_neither_carrying_nor_free():
    sim = small_sim()
    stage(sim, cargos=[[0.0, 0.0], [1.0, 0.0]], dests=[[0.0, 0.05], [-FAR, -FAR]], weights=[2, 3])
    attach(sim, [1, 2], cargo=0)
    actions = zeros(sim)
    actions[0, [1, 2]] = [0.0, 1.0]
    sim.step(actions)  # cargo 0 reaches its destination: 1 and 2 are destroyed
    assert sim.attached[0, [1, 2]].all() and sim.attached_onehot[0, 1].tolist() == [True, False]
    assert not sim.carrying[0, [1, 2]].any() and not sim.free[0, [1, 2]].any()
    assert sim.cargo_features[0, 0].tolist() == [0.2, 0.0, 0.0, 1.0]  # weight 2 of 10, full, delivered
    assert not sim.won[0] and not sim.lost[0]
