"""Pictures of the Cooperation Graph: a panel for the render GIF, and the edge-shifting dashboard PNG.

Both take every colour from ``cg_envs.render.palette``, the palette of the scene frames, so a hunter, its
cluster node and its cluster's row in the dashboard share one colour, and a target is called the same
(``I0``, ``L2``, ``G1``, ``C0``, ``D0``) and coloured by the same type everywhere.

Panel (Pillow, drawn every env step beside the scene): three columns of nodes, agents (left), clusters
(middle, labelled ``c<k>``), targets (right, labelled and coloured by type); an edge from every agent to its
cluster and from every cluster to its target, in the cluster's colour. A legend at the bottom names the
target types and marks retired agents (hollow).

Dashboard (matplotlib, imported when called): over one episode, against env steps, the cluster of every
agent (an agents x steps image in the cluster colours, with a cluster legend) and the target of every
cluster (one step line per cluster in its colour, against the labelled targets), so edge shifting is
visible at a glance.
"""

from __future__ import annotations

import numpy as np

from cg_envs.render import canvas, palette
from cg_envs.render.canvas import Key
from cg_envs.render.palette import cluster_colors, target_colors, target_label, target_type

BACKGROUND = palette.BACKGROUND
INK = palette.INK


def _type_keys(target_names: list[str]) -> list[Key]:
    """One legend key per target type present, in order of first appearance."""
    kinds = list(dict.fromkeys(target_type(n) for n in target_names))
    return [Key(f"{palette.TARGET_TYPES[k][1]}k {palette.TARGET_TYPES[k][2]}", "disc", (palette.TARGET_TYPES[k][0],))
            for k in kinds]


def graph_panel(cluster_of: np.ndarray, target_of: np.ndarray, target_names: list[str], height: int,
                width: int = 360, alive: np.ndarray | None = None) -> np.ndarray:
    """Draw one graph as an ``(height, width, 3) uint8`` panel.

    Args:
        cluster_of: cluster of every agent, ``(N,)``.
        target_of: target of every cluster, ``(K,)``.
        target_names: names of the T targets (``invader_0``, ...: the prefix picks colour and label).
        height: panel height in pixels (match the scene frame).
        width: panel width in pixels.
        alive: optional ``(N,)`` bool; retired agents are drawn hollow.
    """
    cluster_of, target_of = np.asarray(cluster_of), np.asarray(target_of)
    N, K, T = len(cluster_of), len(target_of), len(target_names)
    image = canvas.new_image(width, height)
    draw = canvas.draw_on(image)
    px = canvas.text_px(height)
    keys = _type_keys(target_names) + [Key("retired agent", "ring", (INK,))]
    legend_px = round(0.85 * px)
    legend_h = canvas.legend_size(keys, legend_px, max_width=width - 8)[1]
    top, bottom = 2.2 * px, height - legend_h - 10.0

    def column(n: int) -> list[float]:
        return (top + (np.arange(n) + 0.5) * (bottom - top) / max(n, 1)).tolist()

    ya, yc, yt = column(N), column(K), column(T)
    xa, xc, xt = 0.12 * width, 0.45 * width, 0.76 * width
    colors = cluster_colors(K)
    ccol = [canvas.rgb(c) for c in colors.tolist()]
    tcol = [canvas.rgb(c) for c in target_colors(target_names).tolist()]
    r_agent = max(2.0, min(6.0, 0.35 * (bottom - top) / max(N, 1)))
    r_cluster, r_target = max(4.0, 0.6 * px), max(3.5, 0.5 * px)
    # Pillow draws one shape per call: the loops below run over the agents, clusters and targets of one graph
    for i, k in enumerate(cluster_of.tolist()):
        draw.line((xa, ya[i], xc, yc[k]), fill=ccol[k], width=1)
    for k, t in enumerate(target_of.tolist()):
        draw.line((xc, yc[k], xt, yt[t]), fill=ccol[k], width=3)
    for i, k in enumerate(cluster_of.tolist()):
        retired = alive is not None and not alive[i]
        canvas.disc(draw, xa, ya[i], r_agent, BACKGROUND if retired else ccol[k], ccol[k], 1)
    for k in range(K):
        canvas.disc(draw, xc, yc[k], r_cluster, ccol[k])
        canvas.text(draw, xc - r_cluster - 3, yc[k], f"c{k}", INK, px, anchor="rm", backdrop=BACKGROUND)
    for t, name in enumerate(target_names):
        canvas.disc(draw, xt, yt[t], r_target, tcol[t])
        canvas.text(draw, xt + r_target + 4, yt[t], target_label(name), palette.blend(tcol[t], palette.BLACK, 0.3),
                    px, anchor="lm")
    for label, x in (("agents", xa), ("clusters", xc), ("targets", xt)):
        canvas.text(draw, x, 0.6 * px, label, INK, px, anchor="mt")
    canvas.legend(draw, 4, height - 4, keys, legend_px, anchor="lb", max_width=width - 8)
    return canvas.to_array(image)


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
        from matplotlib.patches import Patch
    except ImportError as exc:
        raise ImportError("the dashboard needs matplotlib: pip install matplotlib") from exc
    cluster_of = np.asarray(history["cluster_of"])
    target_of = np.asarray(history["target_of"])
    S, N = cluster_of.shape
    K, T = target_of.shape[1], len(target_names)
    ccol = [palette.mpl(c) for c in cluster_colors(K)]
    tcol = [palette.mpl(c) for c in target_colors(target_names)]
    fig, axes = plt.subplots(2, 1, figsize=(11, 7.5), sharex=True,
                             gridspec_kw={"height_ratios": [min(max(N, 6), 2 * max(T, 6)), max(T, 6)]})

    # cluster of each agent: an agents x steps image in the cluster colours
    axes[0].imshow(cluster_of.T, aspect="auto", interpolation="nearest", cmap=ListedColormap(ccol),
                   vmin=-0.5, vmax=K - 0.5)
    axes[0].set_ylabel("agent")
    axes[0].set_title("cluster of each agent (colour = cluster, as in the render)")
    handles = [Patch(color=ccol[k], label=f"c{k}") for k in range(K)]
    axes[0].legend(handles=handles, title="cluster", loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8,
                   frameon=False)

    # target of each cluster: one step line per cluster, nudged apart so clusters on one target stay visible
    steps = np.arange(S)
    for k in range(K):  # a few clusters
        nudge = (k - (K - 1) / 2) * min(0.12, 0.6 / K)
        axes[1].step(steps, target_of[:, k] + nudge, where="mid", color=ccol[k], lw=2, label=f"c{k}")
    for t in range(T):  # a light band per target, in its type colour
        axes[1].axhspan(t - 0.5, t + 0.5, color=tcol[t], alpha=0.07, lw=0)
    axes[1].set_yticks(np.arange(T))
    axes[1].set_yticklabels([target_label(n) for n in target_names], fontsize=8)
    for tick, color in zip(axes[1].get_yticklabels(), tcol, strict=True):
        tick.set_color(color)
    axes[1].set_ylim(T - 0.5, -0.5)
    axes[1].set_ylabel("target")
    axes[1].set_xlabel("env step")
    axes[1].set_title("target of each cluster (line colour = cluster)")
    kinds = list(dict.fromkeys(target_type(n) for n in target_names))
    type_handles = [Patch(color=palette.mpl(palette.TARGET_TYPES[k][0]),
                          label=f"{palette.TARGET_TYPES[k][1]}k {palette.TARGET_TYPES[k][2]}") for k in kinds]
    axes[1].legend(handles=type_handles, title="target", loc="upper left", bbox_to_anchor=(1.005, 1.0),
                   fontsize=8, frameon=False)
    for ax in axes:
        for s in history.get("decisions", []):
            ax.axvline(s - 0.5, color="k", lw=0.3, alpha=0.3)
    fig.suptitle(title + ("\n" if title else "") + "thin vertical lines: decision steps (graph adjustments)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
