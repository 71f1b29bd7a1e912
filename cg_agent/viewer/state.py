"""The viewer's episode: one CG controller playing one env slot, one env step at a time, with human overrides.

:class:`ViewerSession` is plain Python (no web framework): the server calls it, the tests drive it directly.

Stepping. ``CGCore.step`` runs a whole decision interval at once; the viewer needs every env step, so
:meth:`ViewerSession.step` plays the same schedule for its one slot one env step at a time: when a decision
is due (``CGCore.steps_until_next_decision`` is 0) the controller observes and its adjustment is applied with
``CooperationGraph.apply`` (several times in a head-start step), then one env step runs the cluster-actions of
the current graph; at the end of each decision interval destroyed agents leave the graph and the head-start
move counter is cleared, as in ``CGCore.step``. Without overrides an episode here is the episode
``CGCore.step`` plays (same seed, same controller, same return).

Overrides. :meth:`ViewerSession.assign` and :meth:`ViewerSession.designate` check their indices at once (a
bad one returns an error message and changes nothing; the episode goes on) and queue the override; the next
:meth:`step` applies the queue through ``CooperationGraph.assign_agent`` / ``designate_cluster`` before the
controller's decision of that step (if one is due), so the controller keeps playing from the new graph.
Edges set by a person are reported in the snapshot until the controller moves them again.
"""

from __future__ import annotations

import base64
import io
from collections.abc import Callable

import numpy as np

from cg_agent.cg_core import CGConfig, CGCore, ResolvedCGConfig
from cg_envs import get_entry
from cg_envs.render.palette import cluster_colors, target_colors, target_label

CONTROLLERS = ("trained", "scripted", "random")

Act = Callable[[dict[str, np.ndarray], CGCore], np.ndarray]


def _hex(colors: np.ndarray) -> list[str]:
    return ["#" + "".join(f"{int(v):02x}" for v in c) for c in np.asarray(colors).tolist()]


def make_act(controller: str, env: str, model=None) -> Callable[[int], Act]:
    """A factory ``seed -> act`` of fresh controller functions ``act(obs, core) -> (1, 4)``, one per episode
    (the random controller is seeded with the episode seed), so a restart with a seed replays the episode."""
    if controller == "trained":
        if model is None:
            raise ValueError("--controller trained needs a run directory (RUN) to load the model from")
        from cg_agent.evaluation import model_controller

        return lambda seed: model_controller(model)
    from cg_agent.env_specs import cg_spec
    from cg_agent.evaluation import scripted_controller
    from cg_agent.scripted_cg import RandomAdjustments

    if controller == "scripted":
        return lambda seed: scripted_controller(cg_spec(env).scripted())
    if controller == "random":
        return lambda seed: scripted_controller(RandomAdjustments(seed=seed))
    raise ValueError(f"unknown controller {controller!r}; known: {list(CONTROLLERS)}")


class ViewerSession:
    """One live episode of a CG controller on one env slot, stepped one env step at a time.

    Args:
        cg_config: the CG configuration (the run's, or ``CGConfig(env=...)``).
        act_factory: ``seed -> act`` (:func:`make_act`); a new controller function at every (re)start.
        seed: episode seed.
        graph_init: optional ``(cluster_of, target_of)`` initial graph (a run's checkpoint).
        controller: name shown on the page.
        frame_size: scene frame height in pixels (0: no frames, e.g. in tests).
    """

    def __init__(self, cg_config: CGConfig | ResolvedCGConfig, act_factory: Callable[[int], Act], seed: int = 0,
                 graph_init=None, controller: str = "scripted", frame_size: int = 320) -> None:
        self.core = CGCore(cg_config, 1)
        if graph_init is not None:
            self.core.graph.set_init(*graph_init)
        self.env = self.core.config.env
        self.controller = controller
        self.act_factory = act_factory
        self.frame_size = int(frame_size)
        self._renderer = get_entry(self.env).load_renderer() if self.frame_size else None
        self.target_names = list(self.core.targets.names)
        self.restart(seed)

    # ------------------------------------------------------------------ episode
    def restart(self, seed: int | None = None) -> None:
        """Start a new episode (with ``seed``, or the current seed again)."""
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
            self.seed = int(seed)
        self.core.reset(seed=self.seed)
        self.act = self.act_factory(self.seed)
        self.need = 0  # env steps left in the current decision interval (0: a decision is due)
        self.episode_return = 0.0
        self.ended = False
        self.success = False
        self.decisions = 0
        self.pending: list[tuple[str, int, int]] = []
        self.log: list[dict] = []  # applied overrides, newest last
        self.human_agent: dict[int, int] = {}  # agent -> cluster set by a person (while it holds)
        self.human_cluster: dict[int, int] = {}  # cluster -> target set by a person (while it holds)
        self.error: str | None = None

    @property
    def t(self) -> int:
        """Env steps played in this episode."""
        return int(self.core.sim.t[0])

    # ------------------------------------------------------------------ overrides
    def _check(self, name: str, value, upper: int) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < upper:
            raise ValueError(f"{name} must be an integer in [0, {upper}), got {value!r}")
        return int(value)

    def _queue(self, kind: str, a, b, names: tuple[str, str], uppers: tuple[int, int]) -> str | None:
        try:
            if self.ended:
                raise ValueError("the episode is over: restart to play another")
            src, dst = self._check(names[0], a, uppers[0]), self._check(names[1], b, uppers[1])
            if kind == "assign" and not self.core.graph.active[0, src]:
                raise ValueError(f"agent {src} was destroyed this episode and cannot be reassigned")
        except ValueError as exc:
            self.error = f"override refused: {exc}"
            return self.error
        self.pending.append((kind, src, dst))
        self.error = None
        return None

    def assign(self, agent, cluster) -> str | None:
        """Queue "agent -> cluster" for the next env step; return an error message (nothing queued) or None."""
        g = self.core.graph
        return self._queue("assign", agent, cluster, ("agent", "cluster"), (g.n_agents, g.n_clusters))

    def designate(self, cluster, target) -> str | None:
        """Queue "cluster -> target" for the next env step; return an error message (nothing queued) or None."""
        g = self.core.graph
        return self._queue("designate", cluster, target, ("cluster", "target"), (g.n_clusters, g.n_targets))

    def _apply_pending(self) -> None:
        graph = self.core.graph
        for kind, src, dst in self.pending:
            try:
                if kind == "assign":
                    before = int(graph.cluster_of[0, src])
                    graph.assign_agent(0, src, dst)
                    self.human_agent[src] = dst
                else:
                    before = int(graph.target_of[0, src])
                    graph.designate_cluster(0, src, dst)
                    self.human_cluster[src] = dst
            except ValueError as exc:  # e.g. the agent was destroyed between the click and this step
                self.error = f"override refused: {exc}"
                continue
            self.log.append({"t": self.t, "kind": kind, "src": src, "from": before, "to": dst})
        self.pending = []

    def _forget_moved(self) -> None:
        """Drop the person's marks on edges the controller has moved since."""
        c, t = self.core.graph.cluster_of[0], self.core.graph.target_of[0]
        self.human_agent = {i: k for i, k in self.human_agent.items() if c[i] == k}
        self.human_cluster = {j: k for j, k in self.human_cluster.items() if t[j] == k}

    # ------------------------------------------------------------------ step
    def step(self) -> bool:
        """Apply queued overrides, let the controller decide if a decision is due, run one env step.

        Returns:
            False when the episode had already ended (nothing is done), else True.
        """
        if self.ended:
            return False
        core = self.core
        self._apply_pending()
        while self.need == 0:
            mu = np.asarray(self.act(core.observe(), core)).reshape(1, 4)
            self.need = int(core.decide(mu)[0])
            self.decisions += 1
        self._forget_moved()
        result = core.sim.step(core.agent_actions(core.sim))
        self.episode_return += float(result.reward[0])
        self.ended = bool(result.terminated[0])
        self.success = bool(result.success[0])
        self.need -= 1
        if self.need == 0 or self.ended:  # end of the decision interval, as in CGCore.step
            core.end_interval(np.ones(1, dtype=bool))
            self.need = 0
        return True

    # ------------------------------------------------------------------ snapshot
    def frame_png(self) -> bytes:
        """The scene of the current step as PNG bytes (agents in their cluster's colour)."""
        from PIL import Image

        if self._renderer is None:
            raise ValueError("this session draws no frames (frame_size=0)")
        core = self.core
        hues = cluster_colors(core.n_clusters)[core.graph.cluster_of[0]]
        img = self._renderer(core.sim, 0, self.frame_size, agent_colors=hues, gathering_points=core.targets.gather)
        buf = io.BytesIO()
        Image.fromarray(img).save(buf, format="PNG", optimize=False, compress_level=3)
        return buf.getvalue()

    def snapshot(self, frame: bool = True) -> dict:
        """The page's view of the episode as plain JSON-ready values (the scene as a base64 PNG if ``frame``)."""
        g, sim = self.core.graph, self.core.sim
        outcome = "running" if not self.ended else ("solved" if self.success else "failed")
        snap = {
            "env": self.env,
            "controller": self.controller,
            "seed": self.seed,
            "t": self.t,
            "max_cycles": int(sim.max_cycles),
            "decisions": self.decisions,
            "return": round(self.episode_return, 4),
            "outcome": outcome,
            "n_agents": g.n_agents,
            "n_clusters": g.n_clusters,
            "n_targets": g.n_targets,
            "cluster_of": g.cluster_of[0].tolist(),
            "target_of": g.target_of[0].tolist(),
            "alive": g.active[0].tolist(),
            "target_labels": [target_label(n) for n in self.target_names],
            "target_colors": _hex(target_colors(self.target_names)),
            "cluster_colors": _hex(cluster_colors(g.n_clusters)),
            "human_agents": sorted(self.human_agent),
            "human_clusters": sorted(self.human_cluster),
            "pending": [{"kind": k, "src": s, "to": d} for k, s, d in self.pending],
            "log": self.log[-8:],
            "error": self.error,
        }
        if frame and self._renderer is not None:
            snap["frame"] = base64.b64encode(self.frame_png()).decode("ascii")
        return snap

    # ------------------------------------------------------------------ commands
    def command(self, msg: dict) -> str | None:
        """Apply one page command (``step``, ``restart``, ``assign``, ``designate``); return an error or None.

        ``play``/``pause``/``speed`` belong to the server's clock and are not handled here.
        """
        cmd = msg.get("cmd") if isinstance(msg, dict) else None
        try:
            if cmd == "step":
                self.step()
                return None
            if cmd == "restart":
                seed = msg.get("seed")
                self.restart(None if seed in (None, "") else _int(seed, "seed"))
                return None
            if cmd == "assign":
                return self.assign(_int(msg.get("agent"), "agent"), _int(msg.get("cluster"), "cluster"))
            if cmd == "designate":
                return self.designate(_int(msg.get("cluster"), "cluster"), _int(msg.get("target"), "target"))
        except ValueError as exc:
            self.error = str(exc)
            return self.error
        self.error = f"unknown command {cmd!r}"
        return self.error


def _int(value, name: str) -> int:
    """A JSON value as an int (ints and integral strings only)."""
    if isinstance(value, bool):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if isinstance(value, int):
        return value
    if isinstance(value, str) and value.strip().lstrip("-").isdigit():
        return int(value)
    raise ValueError(f"{name} must be an integer, got {value!r}")
