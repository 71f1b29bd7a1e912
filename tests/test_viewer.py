"""``cg-agent view`` without a browser: the episode state machine, the page commands and the websocket server."""

from __future__ import annotations

import base64
import json
import socket
import threading
import time

import numpy as np
import pytest

from cg_agent.cg_core import CGConfig, CGCore
from cg_agent.viewer.state import ViewerSession, make_act


def session(env: str = "aii", controller: str = "scripted", seed: int = 3, frame_size: int = 0) -> ViewerSession:
    return ViewerSession(CGConfig(env=env), make_act(controller, env), seed=seed, controller=controller,
                         frame_size=frame_size)


def step_to_quiet(s: ViewerSession) -> None:
    """Step until the next env step has no decision due, so only an override can change the graph then."""
    s.step()
    while s.need <= 1:
        s.step()


def other(current: int, n: int) -> int:
    return (current + 1) % n


def test_an_episode_here_is_the_core_episode():
    s = session("aii", seed=3)
    while s.step():
        pass
    core = CGCore(CGConfig(env="aii"), 1)
    core.reset(seed=3)
    act = make_act("scripted", "aii")(3)
    total, ended = 0.0, False
    while not ended:
        reward, done, solved = core.step(act(core.observe(), core))
        total, ended = total + reward[0], done[0]
    assert s.episode_return == pytest.approx(total) and s.success == solved[0]
    assert s.t == int(core.sim.t[0])
    np.testing.assert_array_equal(s.core.graph.cluster_of, core.graph.cluster_of)


@pytest.mark.parametrize("env", ["aii", "hct"])
def test_override_applied_at_the_next_env_step(env):
    s = session(env)
    step_to_quiet(s)
    g = s.core.graph
    agent = int(np.flatnonzero(g.active[0])[0])
    cluster = other(int(g.cluster_of[0, agent]), g.n_clusters)
    target = other(int(g.target_of[0, 1]), g.n_targets)
    before = (g.cluster_of[0].copy(), g.target_of[0].copy())
    assert s.assign(agent, cluster) is None and s.designate(1, target) is None
    # queued, not yet applied
    np.testing.assert_array_equal(g.cluster_of[0], before[0])
    np.testing.assert_array_equal(g.target_of[0], before[1])
    assert len(s.snapshot(frame=False)["pending"]) == 2
    t = s.t
    s.step()
    assert s.t == t + 1 and not s.pending
    assert g.cluster_of[0, agent] == cluster and g.target_of[0, 1] == target
    snap = s.snapshot(frame=False)
    assert agent in snap["human_agents"] and 1 in snap["human_clusters"]
    assert [e["kind"] for e in snap["log"]] == ["assign", "designate"]
    assert snap["log"][0] == {"t": t, "kind": "assign", "src": agent, "from": int(before[0][agent]), "to": cluster}
    while s.step():  # the controller plays on from the new graph to the end of the episode
        pass
    assert s.snapshot(frame=False)["outcome"] in ("solved", "failed")


def test_the_controller_decides_from_the_overridden_graph():
    s = session("aii")
    s.step()  # the head start: 15 decisions at step 0
    while s.need != 0:  # to the end of a decision interval: the next step starts with a decision
        s.step()
    seen = []
    act = s.act
    s.act = lambda obs, core: (seen.append(core.graph.cluster_of[0].copy()), act(obs, core))[1]
    agent = 0
    cluster = other(int(s.core.graph.cluster_of[0, agent]), s.core.graph.n_clusters)
    s.assign(agent, cluster)
    s.step()  # the override first, then the decision of this step
    assert seen and seen[0][agent] == cluster


@pytest.mark.parametrize("call", [
    lambda s: s.assign(99, 0), lambda s: s.assign(0, 6), lambda s: s.assign(-1, 0), lambda s: s.designate(6, 0),
    lambda s: s.designate(0, 15), lambda s: s.designate(0, 1.5), lambda s: s.assign(True, 0),
    lambda s: s.command({"cmd": "assign", "agent": "x", "cluster": 0}),
    lambda s: s.command({"cmd": "designate", "cluster": 0}), lambda s: s.command({"cmd": "fly"}),
    lambda s: s.command({"cmd": "restart", "seed": -4}),
])
def test_bad_override_is_an_error_and_the_episode_goes_on(call):
    s = session("aii")
    step_to_quiet(s)
    graph = (s.core.graph.cluster_of[0].copy(), s.core.graph.target_of[0].copy())
    t, seed = s.t, s.seed
    message = call(s)
    assert isinstance(message, str) and message
    assert s.snapshot(frame=False)["error"] == message and not s.pending and s.seed == seed
    s.step()
    assert s.t == t + 1 and not s.ended
    np.testing.assert_array_equal(s.core.graph.cluster_of[0], graph[0])
    np.testing.assert_array_equal(s.core.graph.target_of[0], graph[1])
    assert s.assign(0, other(int(graph[0][0]), 6)) is None and s.snapshot(frame=False)["error"] is None


def test_a_destroyed_agent_cannot_be_moved():
    s = session("hct")
    while not (~s.core.graph.active[0]).any() and s.step():
        pass
    dead = np.flatnonzero(~s.core.graph.active[0])
    assert dead.size, "no HCT worker was retired in the scripted episode"
    assert "destroyed" in s.assign(int(dead[0]), 0)
    assert not s.pending


@pytest.mark.parametrize("controller", ["scripted", "random"])
def test_restart_with_a_seed_is_deterministic(controller):
    s = session("aii", controller=controller, seed=5)

    def play(n):
        for _ in range(n):
            s.step()
        return s.snapshot(frame=False)

    first = play(25)
    s.restart(7)
    assert s.t == 0 and s.seed == 7 and s.episode_return == 0.0 and not s.log
    other_seed = play(25)
    assert s.command({"cmd": "restart", "seed": "5"}) is None
    assert play(25) == first
    assert other_seed["seed"] == 7


def test_snapshot_is_json_with_a_png_scene():
    s = session("hct", frame_size=64)
    s.step()
    snap = json.loads(json.dumps(s.snapshot()))
    assert base64.b64decode(snap["frame"])[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(snap["cluster_of"]) == snap["n_agents"] == 50 and len(snap["target_of"]) == snap["n_clusters"]
    assert snap["target_labels"][:2] == ["C0", "C1"] and all(c.startswith("#") for c in snap["cluster_colors"])


def test_trained_controller_needs_a_model():
    with pytest.raises(ValueError, match="run directory"):
        make_act("trained", "aii")


# ---------------------------------------------------------------------------------------------- server


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def serve(s: ViewerSession, **kwargs):
    """Start the viewer server on a free port in a thread; return (server, thread, port)."""
    from cg_agent.viewer.server import make_server

    port = free_port()
    server = make_server(s, port=port, **kwargs)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 10
    while not server.started:
        assert time.monotonic() < deadline and thread.is_alive(), "the viewer server did not start"
        time.sleep(0.05)
    return server, thread, port


def test_server_page_and_websocket():
    pytest.importorskip("starlette", reason="the viewer extra (starlette) is not installed")
    pytest.importorskip("uvicorn", reason="the viewer extra (uvicorn) is not installed")
    from urllib.request import urlopen

    from websockets.sync.client import connect

    s = session("aii", frame_size=48)
    server, thread, port = serve(s, playing=False)
    try:
        html = urlopen(f"http://127.0.0.1:{port}/", timeout=5).read().decode()
        assert "<svg" in html and "http://" not in html.replace('"http://www.w3.org/2000/svg"', "")
        with connect(f"ws://127.0.0.1:{port}/ws", open_timeout=5) as ws:
            first = json.loads(ws.recv(timeout=5))
            assert first["t"] == 0 and first["playing"] is False and first["frame"]
            ws.send(json.dumps({"cmd": "assign", "agent": 42, "cluster": 0}))
            assert "agent must be" in json.loads(ws.recv(timeout=5))["error"]
            ws.send("not json")
            assert "JSON" in json.loads(ws.recv(timeout=5))["error"]
            ws.send(json.dumps({"cmd": "step"}))
            assert json.loads(ws.recv(timeout=5))["t"] == 1
            ws.send(json.dumps({"cmd": "speed", "value": 50}))
            ws.send(json.dumps({"cmd": "play"}))
            deadline = time.monotonic() + 10
            while s.t < 4:
                assert time.monotonic() < deadline, "the episode did not play on"
                ws.recv(timeout=5)
            ws.send(json.dumps({"cmd": "pause"}))
    finally:
        server.should_exit = True
        thread.join(timeout=10)
    assert not thread.is_alive()


# ---------------------------------------------------------------------------------------------- CLI


def test_cli_usage_errors():
    from tests.helpers import cli

    for args, words in ((["view"], "RUN"), (["view", "runs/x", "--env", "aii"], "not both"),
                        (["view", "--env", "aii", "--controller", "trained"], "needs a run directory")):
        proc = cli(*args, check=False)
        assert proc.returncode == 2 and words in proc.stderr, proc.stderr
    assert "reroute" in cli("view", "--help").stdout


def test_cli_serves_and_stops_cleanly_on_ctrl_c():
    pytest.importorskip("uvicorn", reason="the viewer extra (uvicorn) is not installed")
    import signal
    import subprocess
    import sys
    from urllib.request import urlopen

    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "cg_agent.cli", "view", "--env", "hct", "--controller", "random",
                             "--port", str(port), "--speed", "50"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                assert "<svg" in urlopen(f"http://127.0.0.1:{port}/", timeout=2).read().decode()
                break
            except OSError:
                assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
                time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert f"http://127.0.0.1:{port}/" in out and "stopped" in out
