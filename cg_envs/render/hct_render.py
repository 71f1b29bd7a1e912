"""HCT frames: a top-down view (x-y; for ``dim=3`` the scene is projected onto x-y), drawn with Pillow.

Layout of a ``(size, size, 3)`` uint8 frame: a time bar across the top rows (filled to ``t / max_cycles``);
under it one square panel showing the world window ``[-e, e]`` with ``e = layout_radius + 0.4`` (1.7 for the
defaults), with a faint circle through the layout points, ``t = <t>/<max_cycles>`` at the top right and a
legend in a band along the bottom (outside the layout circle, where the scene is nearly always empty), drawn
under the entities so that it never hides one.

Colours (all from ``cg_envs.render.palette``, qualitative tab10 values):

* worker: a small disc, blue; a worker attached to a cargo cyan with a black ring, drawn over the cargo.
  When the caller passes ``agent_colors`` (the CG render: one colour per worker, by cluster) every worker
  is drawn in its own colour and an attached one keeps it, with the black ring. A destroyed worker (its
  cargo delivered) is not drawn.
* cargo ``c``: a square whose side grows with sqrt(weight), light red inside, filled from the bottom in red
  in proportion ``count / weight`` (full = moving), with a dark red border and the label
  ``C<c> <count>/<weight>`` above it.
* destination of cargo ``c``: a green ring of radius 0.1 world units labelled ``D<c>``; a faint red line
  (the route) joins each undelivered cargo to its destination.
* delivered cargo: square, label and destination ring faded 65% toward the background; no route and no
  ``D<c>`` label (the cargo sits on its destination).
* gathering points (only when passed, e.g. the CG targets): grey diamonds labelled ``G<k>``.
* time bar: grey while running, green once every cargo is delivered, red when ``max_cycles`` is reached
  with a cargo undelivered.
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from cg_envs.render import canvas, palette
from cg_envs.render.canvas import Key

if TYPE_CHECKING:
    from cg_envs.core.hct_sim import HCTSim

WORKER = palette.AGENT
WORKER_ATTACHED = palette.AGENT_BUSY
ATTACHED_OUTLINE = palette.BLACK
CARGO = palette.TARGET_TYPES["cargo"][0]
CARGO_TINT = palette.blend(CARGO, palette.BACKGROUND, 0.7)
CARGO_SHADE = palette.blend(CARGO, palette.BLACK, 0.4)
ROUTE = palette.blend(CARGO, palette.BACKGROUND, 0.75)
DEST = palette.TARGET_TYPES["dest"][0]
DEST_LABEL = palette.blend(DEST, palette.BLACK, 0.3)
GATHER = palette.TARGET_TYPES["gather"][0]
GATHER_LABEL = palette.blend(GATHER, palette.BLACK, 0.3)
LAYOUT_CIRCLE = (230, 230, 230)
DEST_RADIUS = 0.1
"""Radius of a destination ring, world units."""
DIM = 0.65
"""How far a delivered cargo's colours are mixed toward the background."""


def _layout(size: int, extent: float) -> tuple[int, canvas.Viewport]:
    """Time-bar height and the panel viewport of a frame of side ``size``."""
    bar = max(3, round(6 * size / 512))
    side = size - bar
    vp = canvas.Viewport(left=(size - side) // 2, top=bar, width=side, height=side, lo=-extent, hi=extent)
    return bar, vp


def legend_keys(by_cluster: bool, gathering_points: bool) -> list[Key]:
    """The rows of the legend."""
    if by_cluster:
        workers = [Key("worker: colour = cluster", "disc", palette.CLUSTERS[:3]),
                   Key("ring: attached", "disc", (palette.CLUSTERS[0],), ATTACHED_OUTLINE, 2)]
    else:
        workers = [Key("worker", "disc", (WORKER,)),
                   Key("attached worker", "disc", (WORKER_ATTACHED,), ATTACHED_OUTLINE, 2)]
    keys = workers + [
        Key("cargo Ck carriers/weight", "square", (CARGO_TINT,), CARGO_SHADE, 2),
        Key("destination Dk", "ring", (DEST,), width=2),
        Key("route", "line", (ROUTE,), width=2),
        Key("delivered", "square", (palette.blend(CARGO_TINT, palette.BACKGROUND, DIM),),
            palette.blend(CARGO_SHADE, palette.BACKGROUND, DIM), 2),
    ]
    if gathering_points:
        keys.append(Key("gathering point Gk", "diamond", (GATHER,)))
    return keys


@lru_cache(maxsize=16)
def _background(size: int, extent: float, layout_radius: float, legend: bool, by_cluster: bool,
                gathering_points: bool):
    """The static part of a frame (border, axes, layout circle, legend); copied per frame."""
    image = canvas.new_image(size, size)
    draw = canvas.draw_on(image)
    _, vp = _layout(size, extent)
    canvas.axis_frame(draw, vp, tick=0.5)
    cx, cy = vp.to_px(0.0, 0.0)
    canvas.ring(draw, float(cx), float(cy), layout_radius * vp.scale, LAYOUT_CIRCLE)
    if legend:
        px = canvas.text_px(size)
        margin = round(0.4 * px)
        canvas.legend(draw, vp.left + margin, vp.bottom - margin, legend_keys(by_cluster, gathering_points),
                      round(0.85 * px), anchor="lb", max_width=vp.width - 2 * margin)
    return image


def render_hct(sim: HCTSim, b: int = 0, size: int = 512, *, agent_colors=None, gathering_points=None,
               legend: bool = True) -> np.ndarray:
    """Draw slot ``b`` of an HCT sim top-down (legend: module docstring).

    Args:
        sim: the batched HCT core (``cg_envs.core.hct_sim.HCTSim``) or any object with the same attributes and
            accessors (``free``, ``carrying``, ``won``, ``lost``).
        b: env slot to draw.
        size: frame side in pixels (>= 32).
        agent_colors: optional ``(N, 3)`` RGB, one colour per worker (the CG render: by cluster); by default
            workers are coloured by state (free / attached).
        gathering_points: optional ``(P, 2)`` or ``(P, 3)`` world points (x-y drawn) shown as grey diamonds
            labelled ``G<k>``.
        legend: draw the legend.

    Returns:
        Shape ``(size, size, 3)`` uint8, a new array.
    """
    if int(size) != size or size < 32:
        raise ValueError(f"size must be an integer >= 32, got {size!r}")
    size = int(size)
    cfg = sim.config
    workers = np.asarray(sim.worker_pos[b], dtype=np.float64)[:, :2]  # (N, 2), dim=3 projected onto x-y
    free = np.asarray(sim.free[b], dtype=bool)  # (N,) alive and not attached
    carrying = np.asarray(sim.carrying[b], dtype=bool)  # (N,) alive and attached
    cargo = np.asarray(sim.cargo_pos[b], dtype=np.float64)[:, :2]  # (C, 2)
    weight = np.asarray(sim.cargo_weight[b], dtype=np.int64)  # (C,)
    count = np.asarray(sim.cargo_count[b], dtype=np.int64)  # (C,)
    delivered = np.asarray(sim.cargo_delivered[b], dtype=bool)  # (C,)
    dest = np.asarray(sim.dest_pos[b], dtype=np.float64)[:, :2]  # (C, 2)
    gather = np.zeros((0, 2)) if gathering_points is None else np.atleast_2d(np.asarray(gathering_points, float))
    gather = gather[:, :2]
    n_w, n_c = len(workers), len(cargo)
    if agent_colors is not None:
        agent_colors = np.asarray(agent_colors, dtype=np.uint8)
        if agent_colors.shape != (n_w, 3):
            raise ValueError(f"agent_colors must have shape ({n_w}, 3), got {agent_colors.shape}")
    t = int(sim.t[b])
    extent = float(cfg.layout_radius) + 0.4
    image = _background(size, extent, float(cfg.layout_radius), bool(legend), agent_colors is not None,
                        len(gather) > 0).copy()
    draw = canvas.draw_on(image)
    bar, vp = _layout(size, extent)

    # time bar: grey while running, green once every cargo is delivered, red when time ran out before that
    won, lost = bool(sim.won[b]), bool(sim.lost[b])
    canvas.time_bar(draw, size, t / cfg.max_cycles, bar, palette.WON if won else palette.LOST if lost
                    else palette.RUNNING)
    px = canvas.text_px(size)
    margin = round(0.4 * px)
    canvas.text(draw, vp.right - margin, vp.top + margin, f"t = {t}/{cfg.max_cycles}", palette.INK, px,
                anchor="rt")

    def faded(color, c: int):
        return palette.blend(color, palette.BACKGROUND, DIM) if delivered[c] else color

    k = size / 512
    lw = max(1, round(2 * k))
    r_worker = max(1.5, 3.0 * k)
    cx, cy = (a.tolist() for a in vp.to_px(cargo[:, 0], cargo[:, 1]))
    dx, dy = (a.tolist() for a in vp.to_px(dest[:, 0], dest[:, 1]))
    wx, wy = (a.tolist() for a in vp.to_px(workers[:, 0], workers[:, 1]))
    gx, gy = (a.tolist() for a in vp.to_px(gather[:, 0], gather[:, 1]))
    dest_r = DEST_RADIUS * vp.scale
    # Pillow draws one shape per call: the loops below run over the entities of one frame
    for j in range(len(gather)):
        canvas.diamond(draw, gx[j], gy[j], max(3.0, 6.0 * k), GATHER)
        canvas.text(draw, gx[j] + 6.0 * k + 1, gy[j] + 6.0 * k, f"G{j}", GATHER_LABEL, px, "lt")
    for c in range(n_c):
        if not delivered[c]:
            draw.line((cx[c], cy[c], dx[c], dy[c]), fill=ROUTE, width=lw)
        canvas.ring(draw, dx[c], dy[c], dest_r, faded(DEST, c), width=lw)
        if not delivered[c]:  # a delivered cargo sits on its destination, and its own label names it
            canvas.text(draw, dx[c] + 0.75 * dest_r + 1, dy[c] - 0.75 * dest_r, f"D{c}", DEST_LABEL, px, "lb")

    colors = np.empty((n_w, 3), dtype=np.uint8)
    if agent_colors is None:
        colors[:] = np.where(carrying[:, None], WORKER_ATTACHED, WORKER)  # destroyed workers are not drawn
    else:
        colors[:] = agent_colors
    fills = [canvas.rgb(c) for c in colors.tolist()]
    for i in np.flatnonzero(free).tolist():
        canvas.disc(draw, wx[i], wy[i], r_worker, fills[i])

    half = ((0.035 + 0.012 * np.sqrt(np.maximum(weight, 0))) * vp.scale).tolist()  # (C,) half side, pixels
    frac = np.clip(count / np.maximum(weight, 1), 0.0, 1.0).tolist()
    for c in range(n_c):
        left, right, top, bottom = cx[c] - half[c], cx[c] + half[c], cy[c] - half[c], cy[c] + half[c]
        draw.rectangle((left, top, right, bottom), fill=faded(CARGO_TINT, c))
        if frac[c] > 0:
            draw.rectangle((left, bottom - frac[c] * 2 * half[c], right, bottom), fill=faded(CARGO, c))
        draw.rectangle((left, top, right, bottom), outline=faded(CARGO_SHADE, c), width=lw)
        canvas.text(draw, cx[c], top - 2 * k - 1, f"C{c} {count[c]}/{weight[c]}", faded(CARGO_SHADE, c),
                    px, "mb")

    for i in np.flatnonzero(carrying).tolist():
        canvas.disc(draw, wx[i], wy[i], r_worker, fills[i], ATTACHED_OUTLINE, 1)
    return canvas.to_array(image)
