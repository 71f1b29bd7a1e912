"""``cg-agent view`` in a real browser: headless Chromium (the Debian package) driven by Playwright.

Skipped where ``/usr/bin/chromium``, Playwright or the viewer extra is missing (``.ci/run`` installs all three).
Playwright's own browser download (``playwright install``) is never used.
"""

from __future__ import annotations

import os
import time

import pytest

from tests.test_viewer import serve, session

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]

if not os.access(CHROMIUM, os.X_OK):
    pytest.skip(f"{CHROMIUM} is not installed (apt-get install -y chromium)", allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (the viewer-test extra)")
pytest.importorskip("starlette", reason="the viewer extra (starlette) is not installed")
pytest.importorskip("uvicorn", reason="the viewer extra (uvicorn) is not installed")


def wait_for(predicate, what: str, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def test_reroute_by_clicks_in_the_browser():
    s = session("aii", frame_size=160)
    s.step()  # past the head start, to a step with no decision due: only the override can change the graph
    while s.need <= 1:
        s.step()
    server, thread, port = serve(s, playing=False)
    try:
        with sync_api.sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            try:
                page = browser.new_page(viewport={"width": 1100, "height": 760})
                page.goto(f"http://127.0.0.1:{port}/")
                # the scene (a PNG frame) and the graph (clickable SVG) render
                page.wait_for_function("document.getElementById('scene').naturalWidth > 0", timeout=10000)
                page.wait_for_selector("#graph circle.agent", timeout=10000)
                g = s.core.graph
                assert page.locator("#graph circle.agent").count() == g.n_agents
                assert page.locator("#graph circle.cluster").count() == g.n_clusters
                assert page.locator("#graph circle.target").count() == g.n_targets
                t = s.t
                agent = 2
                cluster = (int(g.cluster_of[0, agent]) + 1) % g.n_clusters
                # the person's gesture: click the agent, then the cluster
                page.click(f"#agent-{agent}")
                assert "selected" in page.inner_text("#msg")
                page.click(f"#cluster-{cluster}")
                wait_for(lambda: len(s.pending) == 1, "the override to reach the server")
                assert s.t == t and g.cluster_of[0, agent] != cluster  # queued for the next step, not applied
                page.wait_for_selector("#graph line.pending", timeout=5000)
                page.click("#step")
                wait_for(lambda: s.t == t + 1, "the next env step")
                assert g.cluster_of[0, agent] == cluster and s.log[-1]["kind"] == "assign"
                page.wait_for_function(f"document.getElementById('log').innerText.includes('agent a{agent}')",
                                       timeout=5000)
                # a bad index from the page is answered there, and the episode goes on
                page.evaluate("send({cmd: 'designate', cluster: 0, target: 99})")
                page.wait_for_function("document.getElementById('msg').innerText.includes('refused')", timeout=5000)
                page.click("#play")
                wait_for(lambda: s.t >= t + 4, "the episode to play on")
                page.click("#play")  # pause
                wait_for(lambda: not server.config.app.state.player.playing, "the pause to reach the server")
            finally:
                browser.close()
    finally:
        server.should_exit = True
        thread.join(timeout=10)
    assert not thread.is_alive()
