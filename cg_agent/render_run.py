"""Replay one evaluation episode of a trained run: a GIF of the scene beside the graph, and the dashboard.

The episode is evaluation episode 0 by default (seed ``EVAL_SEED_BASE``), played by the deterministic policy
from the fixed graph init of the checkpoint, one frame per env step.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cg_agent.cg_core import CGCore
from cg_agent.graph_render import dashboard_png, graph_panel
from cg_envs import get_entry
from cg_envs.render.palette import cluster_colors
from cg_envs.rollout import EVAL_SEED_BASE


def replay(cfg, model, graph_init, seed: int = EVAL_SEED_BASE, frames: bool = True) -> dict:
    """Play one episode; return the per-env-step graph history and (optionally) the frames.

    Returns:
        ``{"frames": [...], "cluster_of": (S, N), "target_of": (S, K), "decisions": [env steps],
        "return": float, "success": bool, "target_names": [...]}``.
    """
    core = CGCore(cfg.cg_config(), 1)
    core.graph.set_init(*graph_init)
    core.reset(seed=seed)
    names = core.targets.names
    scene = get_entry(cfg.env).load_renderer()
    out = {"frames": [], "cluster_of": [], "target_of": [], "decisions": [], "target_names": names}

    def record(c: CGCore) -> None:
        out["cluster_of"].append(c.graph.cluster_of[0].copy())
        out["target_of"].append(c.graph.target_of[0].copy())
        if frames:
            cluster_of, target_of = c.graph.cluster_of[0], c.graph.target_of[0]
            hues = cluster_colors(len(target_of))[cluster_of]  # each agent in its cluster's colour, as in the panel
            img = scene(c.sim, 0, agent_colors=hues, gathering_points=c.targets.gather)
            panel = graph_panel(cluster_of, target_of, names, img.shape[0], alive=c.sim.alive[0])
            out["frames"].append(np.concatenate([img, panel], axis=1))

    core.env_step_hook = record
    total, ended, success = 0.0, False, False
    while not ended:
        out["decisions"].append(int(core.sim.t[0]))
        action, _ = model.predict(core.observe(), deterministic=True)
        reward, done, solved = core.step(np.asarray(action).reshape(1, 4))
        total += float(reward[0])
        ended, success = bool(done[0]), bool(solved[0])
    out.update(cluster_of=np.array(out["cluster_of"]), target_of=np.array(out["target_of"]))
    out["return"], out["success"] = total, success
    return out


def write_gif(frames: list[np.ndarray], path: str, fps: int = 10) -> None:
    """Write frames as a looping GIF."""
    import imageio.v2 as imageio

    # imageio's annotation of the images differs between releases (list[ArrayLike] refuses a list[ndarray],
    # list being invariant; 2.39.0 takes it): a list of Any satisfies both, with no ignore for one to call unused
    images: list[Any] = list(frames)
    imageio.mimsave(path, images, duration=1000 / fps, loop=0)


def write_dashboard(history: dict, path: str, title: str) -> None:
    """Write the edge-shifting dashboard PNG of a replayed episode."""
    dashboard_png(history, history["target_names"], path, title=title)
