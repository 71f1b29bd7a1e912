"""Screenshots of the viewer page for AII and HCT (scripted controller, one reroute each), by headless Chromium.

    python -m cg_agent.viewer.screenshots results/viewer

Needs the ``viewer-test`` extra (Playwright) and the system's Chromium at ``/usr/bin/chromium``; Playwright's
own browser download is not used. Each env is played to a mid-episode step, one agent is rerouted to
another cluster and one cluster to another target by clicks on the page, one more env step is played (so the
overrides are applied and marked), and the page is saved as ``aii.png`` / ``hct.png``.
"""

from __future__ import annotations

import socket
import sys
import threading
import time
from pathlib import Path

from cg_agent.cg_core import CGConfig
from cg_agent.viewer.server import make_server
from cg_agent.viewer.state import ViewerSession, make_act

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
STEPS = {"aii": 40, "hct": 60}


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _wait(predicate, timeout: float = 20.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError("the viewer did not answer in time")
        time.sleep(0.05)


def shoot(env: str, path: Path, seed: int = 3) -> None:
    from playwright.sync_api import sync_playwright

    s = ViewerSession(CGConfig(env=env), make_act("scripted", env), seed=seed, controller="scripted",
                      frame_size=360)
    for _ in range(STEPS[env]):
        s.step()
    port = _free_port()
    server = make_server(s, port=port, playing=False)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    _wait(lambda: server.started)
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = browser.new_page(viewport={"width": 1240, "height": 800})
            page.goto(f"http://127.0.0.1:{port}/")
            page.wait_for_function("document.getElementById('scene').naturalWidth > 0")
            g = s.core.graph
            agent = int(g.active[0].nonzero()[0][0])
            page.click(f"#agent-{agent}")
            page.click(f"#cluster-{(int(g.cluster_of[0, agent]) + 1) % g.n_clusters}")
            page.click("#cluster-0")
            page.click(f"#target-{(int(g.target_of[0, 0]) + 1) % g.n_targets}")
            _wait(lambda: len(s.pending) == 2)
            page.click("#step")
            _wait(lambda: not s.pending)
            page.wait_for_function("document.getElementById('log').children.length >= 2")
            page.click("#agent-1")  # a selection, to show the hint line
            page.screenshot(path=str(path), full_page=True)
            browser.close()
    finally:
        server.should_exit = True
        thread.join(timeout=10)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0] if argv else "results/viewer")
    out.mkdir(parents=True, exist_ok=True)
    for env in STEPS:
        shoot(env, out / f"{env}.png")
        print(f"wrote {out / f'{env}.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
