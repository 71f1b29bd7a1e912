"""HCT frames: a top-down view (x-y; for ``dim=3`` the scene is projected onto x-y), pure numpy.

Layout of a ``(size, size, 3)`` uint8 frame: a time bar across the top rows (filled to ``t / max_cycles``);
under it one square panel showing the world window ``[-e, e]`` with ``e = layout_radius + 0.4`` (1.7 for the
defaults), with a faint circle through the layout points. Each cargo ``c`` has its own hue (``cargo_hue``),
shared by its destination, its route line, its count label and the workers attached to it.

Colour legend (RGB; "tint" = the cargo's hue mixed 70% toward the background, "shade" = the hue at 60%):

* background ``(250,250,250)``; axes through the origin ``(225,225,225)``; border and ticks every 0.5
  ``(90,90,90)``; a faint circle ``(230,230,230)`` of radius ``layout_radius`` through the layout points.
* cargo: a square whose side grows with sqrt(weight), tint inside, filled from the bottom in the hue in
  proportion ``count / weight`` (full = moving), a shade border, and the label ``count/weight`` above it.
* destination: a ring of radius 0.1 world units in its cargo's hue.
* route: a tint line from each undelivered cargo to its destination.
* free worker: a small slate disc ``(95,110,140)``, radius 3 px at size 512 (sizes scale with ``size``).
* attached worker: a small disc in the shade of its cargo's hue, drawn over the cargo.
* destroyed worker: not drawn.
* delivered cargo: all its colours (square, label, destination) mixed 65% toward the background; no route.
* time bar fill: grey ``(110,110,110)`` while running, green ``(40,160,70)`` once every cargo is delivered,
  red ``(215,35,35)`` when ``max_cycles`` is reached with a cargo undelivered; track ``(225,225,225)``.
* cargo hues: orange, purple, teal, magenta, brown, olive, red, gold (``PALETTE``), then spread around HSV.
"""

from __future__ import annotations

import colorsys
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from cg_envs.render import raster

if TYPE_CHECKING:
    from cg_envs.core.hct_sim import HCTSim

BACKGROUND = (250, 250, 250)
AXES = (225, 225, 225)
FRAME = (90, 90, 90)
LAYOUT_CIRCLE = (230, 230, 230)
FREE_WORKER = (95, 110, 140)
BAR_TRACK = (225, 225, 225)
BAR_RUNNING = (110, 110, 110)
BAR_WON = (40, 160, 70)
BAR_LOST = (215, 35, 35)
TEXT = (90, 90, 90)
PALETTE = ((230, 120, 20), (150, 70, 200), (20, 160, 150), (215, 50, 140),
           (140, 90, 40), (110, 160, 20), (220, 60, 50), (200, 170, 0))
"""Cargo hues (no blue or grey, which mean free workers); beyond eight cargos hues are spread around HSV."""
DEST_RADIUS = 0.1
"""Radius of a destination ring, world units."""
DIM = 0.65
"""How far a delivered cargo's colours are mixed toward the background."""


def cargo_hue(c: int) -> raster.Color:
    """The hue of cargo ``c`` (and of its destination and attached workers)."""
    if c < len(PALETTE):
        return PALETTE[c]
    r, g, b = colorsys.hsv_to_rgb((0.13 + 0.618034 * c) % 1.0, 0.8, 0.8)
    return int(255 * r), int(255 * g), int(255 * b)


def _layout(size: int, extent: float) -> tuple[int, raster.Viewport]:
    """Time-bar height and the panel viewport of a frame of side ``size``."""
    bar = max(3, round(6 * size / 512))
    side = size - bar
    vp = raster.Viewport(left=(size - side) // 2, top=bar, width=side, height=side, lo=-extent, hi=extent)
    return bar, vp


@lru_cache(maxsize=8)
def _background(size: int, extent: float, layout_radius: float) -> np.ndarray:
    """The static part of a frame (border, axes, layout circle); read-only, copied per frame."""
    canvas = raster.new_canvas(size, size, BACKGROUND)
    _, vp = _layout(size, extent)
    raster.axis_frame(canvas, vp, FRAME, AXES, tick=0.5)
    cx, cy = vp.to_px(0.0, 0.0)
    raster.rings(canvas, cx, cy, layout_radius * vp.scale, LAYOUT_CIRCLE)
    canvas.flags.writeable = False
    return canvas


def render_hct(sim: HCTSim, b: int = 0, size: int = 512) -> np.ndarray:
    """Draw slot ``b`` of an HCT sim top-down (legend: module docstring).

    Args:
        sim: the batched HCT core (``cg_envs.core.hct_sim.HCTSim``) or any object with the same attributes.
        b: env slot to draw.
        size: frame side in pixels (>= 32).

    Returns:
        Shape ``(size, size, 3)`` uint8, a new array.
    """
    if int(size) != size or size < 32:
        raise ValueError(f"size must be an integer >= 32, got {size!r}")
    size = int(size)
    cfg = sim.config
    workers = np.asarray(sim.worker_pos[b], dtype=np.float64)[:, :2]  # (N, 2), dim=3 projected onto x-y
    alive = np.asarray(sim.alive[b], dtype=bool)  # (N,)
    attached = np.asarray(sim.attached_to[b], dtype=np.int64)  # (N,), -1 free
    cargo = np.asarray(sim.cargo_pos[b], dtype=np.float64)[:, :2]  # (C, 2)
    weight = np.asarray(sim.cargo_weight[b], dtype=np.int64)  # (C,)
    count = np.asarray(sim.cargo_count[b], dtype=np.int64)  # (C,)
    delivered = np.asarray(sim.cargo_delivered[b], dtype=bool)  # (C,)
    dest = np.asarray(sim.dest_pos[b], dtype=np.float64)[:, :2]  # (C, 2)
    t = int(sim.t[b])
    n_c = len(cargo)
    extent = float(cfg.layout_radius) + 0.4
    canvas = _background(size, extent, float(cfg.layout_radius)).copy()
    bar, vp = _layout(size, extent)

    # time bar: grey while running, green once every cargo is delivered, red when time ran out before that
    won = bool(delivered.all())
    lost = not won and t >= cfg.max_cycles
    raster.time_bar(canvas, t / cfg.max_cycles, bar, BAR_WON if won else BAR_LOST if lost else BAR_RUNNING,
                    BAR_TRACK)
    text_scale = max(1, round(2 * size / 512))
    label = f"T {t}/{cfg.max_cycles}"
    w_text, _ = raster.text_size(label, text_scale)
    right = vp.left + vp.width - 1
    raster.text(canvas, right - w_text - 4 * text_scale, vp.top + 3 * text_scale, label, TEXT, text_scale)

    # colours per cargo: hue, tint and shade, all dimmed once delivered
    hue = np.array([cargo_hue(c) for c in range(n_c)], dtype=np.float64).reshape(n_c, 3)
    tint = hue + (np.asarray(BACKGROUND) - hue) * 0.7
    shade = hue * 0.6
    dim = np.where(delivered, DIM, 0.0)[:, None]
    bg = np.asarray(BACKGROUND, dtype=np.float64)
    hue, tint, shade = (np.rint(a + (bg - a) * dim).astype(np.uint8) for a in (hue, tint, shade))

    k = size / 512
    lw = max(1, round(2 * k))
    cx, cy = vp.to_px(cargo[:, 0], cargo[:, 1])
    dx, dy = vp.to_px(dest[:, 0], dest[:, 1])
    route = ~delivered
    raster.lines(canvas, cx[route], cy[route], dx[route], dy[route], tint[route], thickness=lw)
    raster.rings(canvas, dx, dy, DEST_RADIUS * vp.scale, hue, thickness=lw)

    wx, wy = vp.to_px(workers[:, 0], workers[:, 1])
    r_worker = max(1.5, 3.0 * k)
    free = alive & (attached < 0)
    raster.discs(canvas, wx[free], wy[free], r_worker, FREE_WORKER)

    half = (0.035 + 0.012 * np.sqrt(np.maximum(weight, 0))) * vp.scale  # (C,) half side, pixels
    frac = np.clip(count / np.maximum(weight, 1), 0.0, 1.0)
    for c in range(n_c):  # a handful of cargos: one square, fill bar and label each
        left, right, top, bottom = cx[c] - half[c], cx[c] + half[c], cy[c] - half[c], cy[c] + half[c]
        raster.fill_rect(canvas, left, top, right, bottom, tuple(tint[c]))
        raster.fill_rect(canvas, left, bottom - frac[c] * 2 * half[c], right, bottom, tuple(hue[c]))
        raster.rect_outline(canvas, np.ceil(left), np.ceil(top), np.floor(right), np.floor(bottom),
                            tuple(shade[c]), thickness=lw)
        text = f"{count[c]}/{weight[c]}"
        w_text, h_text = raster.text_size(text, text_scale)
        raster.text(canvas, cx[c] - w_text / 2, top - h_text - 2 * text_scale, text, tuple(shade[c]),
                    text_scale)

    on = alive & (attached >= 0) & (attached < n_c)
    raster.discs(canvas, wx[on], wy[on], r_worker, shade[attached[on]])
    return canvas
