"""The viewer's web server: one page (``GET /``) and one websocket (``/ws``) over a :class:`ViewerSession`.

Starlette app served by uvicorn on 127.0.0.1 only. The page and everything it uses are one inline HTML file
(``page.html`` beside this module): no resource from the internet. The websocket sends a snapshot of the
episode (``ViewerSession.snapshot``: the scene as a base64 PNG, the graph as JSON) after every env step and
every command, to every open page; the page sends commands as JSON::

    {"cmd": "play"} {"cmd": "pause"} {"cmd": "speed", "value": 10} {"cmd": "step"}
    {"cmd": "restart", "seed": 3} {"cmd": "assign", "agent": 4, "cluster": 2}
    {"cmd": "designate", "cluster": 2, "target": 0}

A refused command (a bad index, a malformed message) is answered with the error in the snapshot; the episode
goes on. While playing, the server steps the episode ``speed`` env steps per second and pauses at its end.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from importlib import resources

from cg_agent.viewer.state import ViewerSession

SPEEDS = (1, 2, 5, 10, 20, 50)
"""Env steps per second the page offers."""


def page_html() -> str:
    """The page, one self-contained HTML file."""
    return resources.files("cg_agent.viewer").joinpath("page.html").read_text(encoding="utf-8")


class Player:
    """The server side of the page: the session, the play clock and the open websockets (one event loop)."""

    def __init__(self, session: ViewerSession, speed: float = 10.0, playing: bool = True) -> None:
        self.session = session
        self.speed = float(speed)
        self.playing = playing
        self.clients: set = set()
        self._wake = asyncio.Event()

    def status(self) -> dict:
        snap = self.session.snapshot()
        snap.update(playing=self.playing and not self.session.ended, speed=self.speed, speeds=list(SPEEDS))
        return snap

    async def broadcast(self) -> None:
        if not self.clients:
            return
        text = json.dumps(self.status())
        for ws in list(self.clients):
            try:
                await ws.send_text(text)
            except Exception:  # a page closed mid-send: drop it
                self.clients.discard(ws)

    def handle(self, msg) -> None:
        """One command from a page (play clock here, the rest by the session)."""
        cmd = msg.get("cmd") if isinstance(msg, dict) else None
        if cmd == "play":
            self.playing = True
        elif cmd == "pause":
            self.playing = False
        elif cmd == "speed":
            try:
                value = float(msg.get("value"))
            except (TypeError, ValueError):
                value = float("nan")
            if not 0 < value <= 1000:
                self.session.error = f"speed must be env steps per second in (0, 1000], got {msg.get('value')!r}"
            else:
                self.speed = value
        else:
            if cmd == "step":
                self.playing = False
            self.session.command(msg)
        self._wake.set()

    async def run(self) -> None:
        """The play clock: step while playing, at ``speed`` env steps per second."""
        while True:
            if self.playing and not self.session.ended:
                start = time.monotonic()
                self.session.step()
                await self.broadcast()
                delay = max(0.0, 1.0 / self.speed - (time.monotonic() - start))
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(self._wake.wait(), timeout=delay or 0.001)
            else:
                await self._wake.wait()
            self._wake.clear()


def make_app(session: ViewerSession, speed: float = 10.0, playing: bool = True):
    """The Starlette app of one session (``app.state.player`` is its :class:`Player`)."""
    from starlette.applications import Starlette
    from starlette.responses import HTMLResponse, Response
    from starlette.routing import Route, WebSocketRoute
    from starlette.websockets import WebSocketDisconnect

    holder: dict = {}

    @contextlib.asynccontextmanager
    async def lifespan(app):
        player = Player(session, speed=speed, playing=playing)
        app.state.player = player
        holder["player"] = player
        task = asyncio.create_task(player.run())
        try:
            yield
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    html = page_html()

    async def index(request):
        return HTMLResponse(html)

    async def favicon(request):
        return Response(status_code=204)

    async def ws_endpoint(websocket):
        player = holder["player"]
        await websocket.accept()
        player.clients.add(websocket)
        try:
            await websocket.send_text(json.dumps(player.status()))
            while True:
                text = await websocket.receive_text()
                try:
                    msg = json.loads(text)
                except json.JSONDecodeError:
                    msg = None
                if not isinstance(msg, dict):
                    session.error = f"not a JSON command object: {text[:80]!r}"
                else:
                    player.handle(msg)
                await player.broadcast()
        except WebSocketDisconnect:
            pass
        finally:
            player.clients.discard(websocket)

    return Starlette(routes=[Route("/", index), Route("/favicon.ico", favicon), WebSocketRoute("/ws", ws_endpoint)],
                     lifespan=lifespan)


def make_server(session: ViewerSession, port: int = 8765, speed: float = 10.0, playing: bool = True):
    """A ``uvicorn.Server`` on 127.0.0.1:``port`` (``server.run()`` blocks and stops on Ctrl-C)."""
    import uvicorn

    config = uvicorn.Config(make_app(session, speed=speed, playing=playing), host="127.0.0.1", port=port,
                            log_level="warning", ws="auto", lifespan="on", timeout_graceful_shutdown=2)
    return uvicorn.Server(config)
