"""AII rules in closed form, on the batched core (exact where the rule is exact)."""

from __future__ import annotations

import numpy as np
import pytest

from cg_envs.core.aii_sim import AIIConfig, AIISim


def quiet_sim(n_envs: int = 1, **kwargs) -> AIISim:
    """A reset sim whose invaders sit far from everything and whose hunters are far from the invaders."""
    sim = AIISim(AIIConfig(**kwargs), n_envs=n_envs)
    sim.reset(seed=0)
    return sim


def test_free_mover_reaches_terminal_speed():
    sim = quiet_sim()
    sim.hunter_pos[:] = np.linspace(-1, 1, 15)[None, :, None]
    action = np.zeros((1, 15, 3))
    action[..., 0] = 1.0  # constant unit force along x
    for _ in range(60):
        sim.step(action)
        sim.done[:] = False
        sim.t[:] = 0  # keep the episode alive: this test is about kinematics only
    expected = (20.0 / 14.0) * 0.1 / 0.25
    np.testing.assert_allclose(sim.hunter_vel[0, :, 0], expected, rtol=1e-6)
    np.testing.assert_allclose(sim.hunter_vel[0, :, 1:], 0.0, atol=1e-12)


def test_action_norm_is_clipped_to_one():
    sim = quiet_sim()
    big = np.zeros((1, 15, 3))
    big[..., 1] = 7.0
    sim.step(big)
    # one step from rest: v = (20 * 1 / 14) * 0.1 (the action was scaled to unit norm)
    np.testing.assert_allclose(sim.hunter_vel[0, :, 1], 20.0 / 14.0 * 0.1)


@pytest.mark.parametrize("n", [0, 1, 2, 3, 4])
def test_held_invader_terminal_velocity(n):
    """An invader held by n motionless hunters reaches 0.571 * (1 - 0.55 n), capped at 0.6."""
    sim = quiet_sim(n_hunters=15)
    sim.landmark_pos[0] = np.array([[100.0 + 10 * k, 0.0, 0.0] for k in range(6)])  # far away: no loss
    sim.invader_goal[0] = 0
    sim.invader_pos[0] = np.array([[0.0, 0.0, 0.0]] + [[0.0, 50.0 + 10 * k, 0.0] for k in range(4)])
    sim.vel[:] = 0.0
    zero = np.zeros((1, 15, 3))
    for _ in range(80):
        # keep n hunters on the invader (inside the hold radius), the rest far away
        sim.hunter_pos[0, :] = [0.0, -30.0, 0.0]
        sim.hunter_pos[0, :n] = sim.invader_pos[0, 0]
        sim.hunter_vel[0] = 0.0
        sim.step(zero)
        sim.done[:], sim.t[:] = False, 0
    expected = 0.5714285714285714 * (1 - 0.55 * n)
    expected = float(np.sign(expected) * min(abs(expected), 0.6))
    np.testing.assert_allclose(sim.invader_vel[0, 0, 0], expected, rtol=1e-6)
    assert sim.hold_count[0, 0] == n


def test_landmark_kill_gives_minus_one_and_ends():
    sim = quiet_sim()
    lm = sim.landmark_pos[0, 3].copy()
    sim.invader_pos[0, 2] = lm + np.array([0.31, 0.0, 0.0])
    sim.invader_goal[0, 2] = 3
    sim.vel[:] = 0.0
    sim.hunter_pos[0] = [0.0, 0.0, -1.0]  # away from every invader
    result = sim.step(np.zeros((1, 15, 3)))  # moves 0.0143 toward it: 0.2957 <= 0.3
    assert result.terminated[0] and not result.success[0]
    assert result.reward[0] == -1.0
    assert not sim.landmark_alive[0, 3] and sim.landmark_alive[0].sum() == 5
    with pytest.raises(RuntimeError, match="reset"):
        sim.step(np.zeros((1, 15, 3)))


def test_any_landmark_counts_not_only_the_goal():
    sim = quiet_sim()
    sim.invader_pos[0, 0] = sim.landmark_pos[0, 1] + np.array([0.0, 0.0, 0.1])
    sim.invader_goal[0, 0] = 4
    assert sim.step(np.zeros((1, 15, 3))).reward[0] == -1.0


def test_time_limit_wins():
    sim = quiet_sim(max_cycles=5)
    for _ in range(4):
        r = sim.step(np.zeros((1, 15, 3)))
        assert not r.terminated[0] and r.reward[0] == 0.0
    r = sim.step(np.zeros((1, 15, 3)))
    assert r.terminated[0] and r.success[0] and r.reward[0] == 1.0


def test_threat_cleared_wins_and_loss_beats_win():
    sim = quiet_sim()
    sim.invader_pos[0] = [[5.0, 0.0, 0.0]] * 5
    sim.invader_pos[0, :, 1] = np.arange(5)
    sim.landmark_pos[0, 0] = [20.0, 20.0, 0.0]
    r = sim.step(np.zeros((1, 15, 3)))
    assert r.terminated[0] and r.success[0] and r.reward[0] == 1.0
    # now all invaders are out, but one sits on a (far) landmark: the loss wins
    sim = quiet_sim()
    sim.invader_pos[0] = [[5.0, 0.0, 0.0]] * 5
    sim.landmark_pos[0, 0] = [5.0, 0.0, 0.0]
    r = sim.step(np.zeros((1, 15, 3)))
    assert r.terminated[0] and not r.success[0] and r.reward[0] == -1.0


def test_intercept_bonus_paid_once_per_invader():
    sim = quiet_sim(reward_mode="intercept_bonus", max_cycles=50)
    sim.landmark_pos[0] = [[100.0 + 10 * k, 0.0, 0.0] for k in range(6)]
    sim.invader_pos[0] = [[0.0, 10.0 * k, 0.0] for k in range(5)]
    sim.vel[:] = 0.0
    total = 0.0
    for step in range(49):
        sim.hunter_pos[0] = [0.0, -30.0, 0.0]
        sim.hunter_pos[0, 0:3] = sim.invader_pos[0, 0]  # invader 0 held by 3 every step
        if step >= 10:
            sim.hunter_pos[0, 3:6] = sim.invader_pos[0, 1]  # invader 1 held from step 10 on
        sim.hunter_pos[0, 6:8] = sim.invader_pos[0, 2]  # invader 2 only by 2: no bonus
        r = sim.step(np.zeros((1, 15, 3)))
        total += r.reward[0]
    assert total == pytest.approx(0.10, abs=1e-12)
    assert sim.bonus_paid[0].tolist() == [True, True, False, False, False]
    sparse = quiet_sim(reward_mode="sparse")
    sparse.hunter_pos[0, 0:3] = sparse.invader_pos[0, 0]
    assert sparse.step(np.zeros((1, 15, 3))).reward[0] == 0.0


def brute_force_obs(sim: AIISim, b: int, i: int) -> np.ndarray:
    """The observation layout of cg_envs/aii.py written out naively."""
    cfg = sim.config
    p, v = sim.hunter_pos[b], sim.hunter_vel[b]
    parts = [p[i], v[i], [sim.t[b] / cfg.max_cycles]]
    for j in range(cfg.n_hunters):
        if j != i:
            parts += [p[j] - p[i], v[j] - v[i]]
    for k in range(cfg.n_invaders):
        holders = (np.linalg.norm(p - sim.invader_pos[b, k], axis=1) <= cfg.hold_radius).sum()
        parts += [sim.invader_pos[b, k] - p[i], sim.invader_vel[b, k] - v[i], [holders / 3]]
    for k in range(cfg.n_landmarks):
        parts += [sim.landmark_pos[b, k] - p[i], -v[i], [float(sim.landmark_alive[b, k])]]
    return np.concatenate([np.asarray(x, dtype=np.float64) for x in parts])


@pytest.mark.parametrize("sizes", [dict(), dict(n_hunters=6, n_invaders=2, n_landmarks=3)])
def test_observation_layout_matches_spec(sizes):
    sim = AIISim(AIIConfig(**sizes), n_envs=3)
    sim.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(7):
        sim.step(rng.uniform(-1, 1, (3, sim.n_agents, 3)))
    sim.hunter_pos[1, 0:3] = sim.invader_pos[1, 0]  # make a hold count non-zero
    obs = sim.observations()
    assert obs.shape == (3, sim.n_agents, sim.config.obs_dim) and obs.dtype == np.float32
    for b in range(3):
        for i in range(sim.n_agents):
            np.testing.assert_allclose(obs[b, i], brute_force_obs(sim, b, i), rtol=1e-6, atol=1e-6)
    assert obs[1, 0, 7 + 6 * (sim.n_agents - 1) + 6] == pytest.approx(1.0)


def test_state_layout():
    sim = quiet_sim()
    s = sim.state()
    assert s.shape == (1, 6 * 15 + 7 * 5 + 4 * 6 + 1) and s.dtype == np.float32
    np.testing.assert_allclose(s[0, :3], sim.hunter_pos[0, 0], rtol=1e-6)
    np.testing.assert_allclose(s[0, 90:93], sim.invader_pos[0, 0], rtol=1e-6)


def test_spawn_distribution_follows_reference():
    sim = AIISim(n_envs=200)
    sim.reset(seed=1)
    assert np.abs(sim.hunter_pos).max() <= 1.25
    r = np.linalg.norm(sim.invader_pos, axis=-1)
    assert r.min() >= 4.0 and r.max() <= 4.4
    elev = np.arcsin(sim.invader_pos[..., 2] / r)
    assert np.abs(elev).max() <= 0.35 * np.pi
    np.testing.assert_allclose(np.linalg.norm(sim.landmark_pos, axis=-1), 1.0)
    assert np.all(sim.landmark_pos[..., 2] == 0.0)
    # each invader heads for the landmark nearest to it at reset
    d = np.linalg.norm(sim.invader_pos[:, :, None] - sim.landmark_pos[:, None], axis=-1)
    np.testing.assert_array_equal(sim.invader_goal, d.argmin(-1))


@pytest.mark.parametrize(
    "kwargs",
    [dict(n_hunters=0), dict(n_invaders=-1), dict(max_cycles=2.5), dict(reward_mode="dense"),
     dict(hold_radius=-0.1), dict(damping=1.5), dict(invader_spawn_max=3.0), dict(dt=float("nan"))],
)
def test_bad_config_raises(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        AIIConfig(**kwargs)


def test_unknown_config_key_raises():
    with pytest.raises(ValueError, match="n_huntres"):
        AIIConfig.from_kwargs(n_huntres=3)


# --------------------------------------------------------------------------------------------- accessors
def _episodes(steps: int = 200):
    """Yield ``(sim, counts_before, result)`` along batched episodes that end in every way.

    Six slots, ``max_cycles=60``: slots 0-2 scripted, 3-5 random actions (they lose landmarks or run out
    the clock); every 25 steps slot 0's invaders are put at radius 4.6, so the step clears the threat.
    """
    from cg_envs.policies import ScriptedAII

    sim = AIISim(AIIConfig(max_cycles=60), n_envs=6)
    sim.reset(seed=0)
    policy, rng = ScriptedAII(), np.random.default_rng(0)
    for t in range(steps):
        actions = policy.act(sim)
        actions[3:] = rng.uniform(-1, 1, actions[3:].shape)
        if t % 25 == 0:
            way = rng.normal(size=(sim.config.n_invaders, 3))
            sim.invader_pos[0] = 4.6 * way / np.linalg.norm(way, axis=1, keepdims=True)
        counts_before = sim.hold_counts()
        result = sim.step(actions)
        yield sim, counts_before, result
        if sim.done.any():
            sim.reset_slots(sim.done)


def test_accessors_match_a_brute_force_reading_of_the_rules():
    import math

    ends = {"cleared": 0, "time": 0, "lost": 0, "held": 0}
    for step, (sim, counts_before, result) in enumerate(_episodes()):
        cfg = sim.config
        # the step scales each invader's force by the counts at its start: hold_count records exactly those
        np.testing.assert_array_equal(sim.hold_count, counts_before)
        holds, counts = sim.holds(), sim.hold_counts()
        assert holds.shape == (6, cfg.n_hunters, cfg.n_invaders) and holds.dtype == bool
        assert counts.shape == (6, cfg.n_invaders) and counts.dtype == np.int64
        hunters, invaders = sim.hunter_pos.tolist(), sim.invader_pos.tolist()  # plain floats: fast loops
        if step % 5 == 0:
            near = [[[math.dist(h, i) <= cfg.hold_radius for i in inv] for h in hun]
                    for hun, inv in zip(hunters, invaders, strict=True)]
            assert holds.tolist() == near, step
            assert counts.tolist() == [[sum(col) for col in zip(*slot, strict=True)] for slot in near]
        won, threat_cleared, landmark_lost = sim.won.tolist(), sim.threat_cleared.tolist(), sim.landmark_lost.tolist()
        for b in range(sim.n_envs):
            cleared = all(math.hypot(*p) > cfg.clear_distance for p in invaders[b])
            lost = not all(sim.landmark_alive[b].tolist())
            assert threat_cleared[b] == cleared and landmark_lost[b] == lost, (step, b)
            assert won[b] == (not lost and (cleared or sim.t[b] >= cfg.max_cycles)), (step, b)
            # and they agree with what the step reported for this slot
            if result.terminated[b]:
                assert won[b] == result.success[b] and landmark_lost[b] == (not result.success[b])
                ends["lost" if lost else "cleared" if cleared else "time"] += 1
            else:
                assert not won[b] and not landmark_lost[b]
        ends["held"] += int((counts >= 3).sum())
    assert min(ends.values()) > 0, ends  # every way of ending (and triple holds) was seen


def test_agent_pos_and_vel_are_the_hunters():
    sim = quiet_sim(n_envs=2)
    assert sim.agent_pos.shape == sim.agent_vel.shape == (2, 15, 3)
    assert sim.agent_pos is sim.hunter_pos and sim.agent_vel is sim.hunter_vel
    sim.agent_pos[1, 4] = [0.5, -0.5, 0.25]  # views: writing through them moves the hunter
    np.testing.assert_array_equal(sim.pos[1, 4], [0.5, -0.5, 0.25])
    sub = sim.subset(np.array([1]))
    assert sub.agent_pos.shape == (1, 15, 3) and np.shares_memory(sub.agent_pos, sub.pos)
    np.testing.assert_array_equal(sub.agent_pos[0, 4], [0.5, -0.5, 0.25])


def test_hold_radius_is_inclusive_in_holds():
    sim = quiet_sim()
    sim.hunter_pos[0] = [0.0, -30.0, 0.0]
    sim.invader_pos[0, 0] = [1.0, 2.0, 0.0]
    sim.hunter_pos[0, 0] = [1.0, 2.0, 0.0]
    sim.hunter_pos[0, 1] = [1.0, 2.0, 0.3]  # exactly hold_radius away (0.3 is exact as a difference here)
    sim.hunter_pos[0, 2] = [1.0, 2.0, 0.30001]
    assert sim.holds()[0, :3, 0].tolist() == [True, True, False]
    assert sim.hold_counts()[0, 0] == 2
