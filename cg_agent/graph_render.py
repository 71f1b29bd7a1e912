"""Pictures of the Cooperation Graph: a panel for the render GIF, and the edge-shifting dashboard PNG.

Panel (numpy raster, drawn every env step beside the scene): three columns of nodes, agents (left),
clusters (middle), targets (right); an edge from every agent to its cluster and from every cluster to its
target, coloured by cluster, so one sees which agents are in which cluster and which cluster serves which
target. Target nodes are coloured by type (AII: invader red, landmark green, gathering point grey; HCT:
cargo orange, destination purple, gathering point grey).

Dashboard (matplotlib, lazily imported): over one episode, against env steps, the cluster of every agent
(an agents x steps image coloured by cluster) and the target of every cluster (clusters x steps, coloured by
target), so edge shifting is visible at a glance.
"""

from __future__ import annotations

import numpy as np

from cg_envs.render import raster

BACKGROUND = (250, 250, 247)
INK = (60, 60, 60)
PALETTE = np.array(
    [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
     (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)],
    dtype=np.int64,
)


def cluster_colors(n: int) -> np.ndarray:
    """``(n, 3)`` distinct colours (cycled after ten)."""
    return PALETTE[np.arange(n) % len(PALETTE)]


def target_colors(names: list[str]) -> np.ndarray:
    """``(T, 3)`` colours by target type (from the target names of ``cg_agent.targets``)."""
    by_type = {"invader": (214, 39, 40), "landmark": (44, 160, 44), "cargo": (255, 127, 14),
               "dest": (148, 103, 189), "gather": (150, 150, 150)}
    return np.array([by_type[n.split("_")[0]] for n in names], dtype=np.int64)


def graph_panel(cluster_of: np.ndarray, target_of: np.ndarray, target_names: list[str], height: int,
                width: int = 360, alive: np.ndarray | None = None) -> np.ndarray:
    """Draw one graph as an ``(height, width, 3) uint8`` panel.

    Args:
        cluster_of: cluster of every agent, ``(N,)``.
        target_of: target of every cluster, ``(K,)``.
        target_names: names of the T targets (their prefix picks the colour).
        height: panel height in pixels (match the scene frame).
        width: panel width in pixels.
        alive: optional ``(N,)`` bool; dead agents are drawn hollow.
    """
    N, K, T = len(cluster_of), len(target_of), len(target_names)
    canvas = raster.new_canvas(height, width, BACKGROUND)
    top, bottom = 24.0, height - 12.0

    def column(n: int) -> np.ndarray:
        return top + (np.arange(n) + 0.5) * (bottom - top) / n

    ya, yc, yt = column(N), column(K), column(T)
    xa, xc, xt = 0.15 * width, 0.5 * width, 0.85 * width
    colors = cluster_colors(K)
    raster.lines(canvas, np.full(N, xa), ya, np.full(N, xc), yc[cluster_of], colors[cluster_of])
    raster.lines(canvas, np.full(K, xc), yc, np.full(K, xt), yt[target_of], colors, thickness=2)
    r_agent = max(2.0, min(6.0, 0.35 * (bottom - top) / N))
    raster.discs(canvas, np.full(N, xa), ya, r_agent, colors[cluster_of])
    if alive is not None and (~alive).any():
        dead = ~alive
        raster.discs(canvas, np.full(dead.sum(), xa), ya[dead], r_agent - 1, BACKGROUND)
    raster.discs(canvas, np.full(K, xc), yc, 7.0, colors)
    raster.discs(canvas, np.full(T, xt), yt, 6.0, target_colors(target_names))
    for label, x in (("AGENTS", xa), ("CLUSTERS", xc), ("TARGETS", xt)):
        w, _ = raster.text_size(label, 2)
        raster.text(canvas, x - w / 2, 6, label, INK, 2)
    return canvas


def dashboard_png(history: dict, target_names: list[str], path: str, title: str = "") -> None:
    """Write the edge-shifting dashboard of one episode.

    Args:
        history: ``{"cluster_of": (S, N) ints, "target_of": (S, K) ints, "decisions": list of env steps}``.
        target_names: names of the T targets.
        path: PNG path.
        title: figure title.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.colors import ListedColormap
    except ImportError as exc:  # pragma: no cover - matplotlib is a dependency
        raise ImportError("the dashboard needs matplotlib: pip install matplotlib") from exc
    cluster_of = np.asarray(history["cluster_of"])
    target_of = np.asarray(history["target_of"])
    K, T = target_of.shape[1], len(target_names)
    ratios = [cluster_of.shape[1], 2 * K]
    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True, gridspec_kw={"height_ratios": ratios})
    cmap_k = ListedColormap(cluster_colors(K) / 255.0)
    axes[0].imshow(cluster_of.T, aspect="auto", interpolation="nearest", cmap=cmap_k, vmin=-0.5, vmax=K - 0.5)
    axes[0].set_ylabel("agent")
    axes[0].set_title("cluster of each agent (colour = cluster)")
    cmap_t = ListedColormap(plt.get_cmap("tab20")(np.arange(T) % 20)[:, :3])
    im = axes[1].imshow(target_of.T, aspect="auto", interpolation="nearest", cmap=cmap_t, vmin=-0.5, vmax=T - 0.5)
    axes[1].set_ylabel("cluster")
    axes[1].set_xlabel("env step")
    axes[1].set_title("target of each cluster (colour = target)")
    cbar = fig.colorbar(im, ax=axes[1], ticks=np.arange(T))
    cbar.ax.set_yticklabels(target_names, fontsize=7)
    for ax in axes:
        for s in history.get("decisions", []):
            ax.axvline(s - 0.5, color="k", lw=0.3, alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
