"""AII frames: a top view (x-y) and a side view (x-z) side by side, pure numpy.

Layout of an ``(size, 2 * size, 3)`` uint8 frame: a time bar across the top rows (filled to
``t / max_cycles``); under it two square panels showing the world window ``[-e, e]`` with
``e = max(clear_distance, invader_spawn_max) + 0.16`` (4.6 for the defaults). The left panel looks down the
z axis (x to the right, y up); the right panel looks along +y (x to the right, z up). Within each panel the
discs are painted in depth order: higher z on top in the top view, smaller y (nearer) on top in the side view.
Labels ``TOP X-Y``, ``SIDE X-Z`` and ``T <t>/<max_cycles>`` are drawn in a 3x5 pixel font.

Colour legend (RGB):

* background ``(250,250,250)``; axes through the origin ``(225,225,225)``; panel border and unit ticks
  ``(90,90,90)``; the clear-distance circle (beyond it on every invader, the threat is cleared), faint
  ``(200,215,235)``.
* hunter: blue disc ``(35,90,215)``, radius 4 px at size 512 (sizes scale with ``size``).
* hunter holding an invader (within ``hold_radius``): cyan disc ``(0,200,255)`` with a black ring.
* invader: red disc ``(215,35,35)``, radius 5 px, plus a red rim drawn over everything (so a held invader
  stays visible under its hunters).
* hold-radius circle around each invader, coloured by how many hunters hold it: 0 faint ``(240,195,195)``
  1 px; 1 gold ``(235,185,0)``; 2 orange ``(245,120,0)``; >= 3 (pushed back) violet ``(150,40,210)``, 2 px.
* landmark alive: green disc ``(40,160,70)``, radius 6 px, with a faint kill-radius circle ``(195,230,200)``.
* landmark destroyed: dark grey disc ``(70,70,70)`` with a black cross, no kill-radius circle.
* time bar fill: grey ``(110,110,110)`` while running, green ``(40,160,70)`` once won (threat cleared or
  ``max_cycles`` survived), red ``(215,35,35)`` once a landmark is lost; track ``(225,225,225)``.

Hold counts are computed from the positions shown (hunters within ``hold_radius``, inclusive), so a frame
always agrees with itself; the sim's own ``hold_count`` is from the start of the last step.
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from cg_envs.render import raster

if TYPE_CHECKING:
    from cg_envs.core.aii_sim import AIISim

BACKGROUND = (250, 250, 250)
AXES = (225, 225, 225)
FRAME = (90, 90, 90)
CLEAR_CIRCLE = (200, 215, 235)
HUNTER = (35, 90, 215)
HUNTER_HOLDING = (0, 200, 255)
HOLDING_OUTLINE = (0, 0, 0)
INVADER = (215, 35, 35)
HOLD_RING = ((240, 195, 195), (235, 185, 0), (245, 120, 0), (150, 40, 210))
"""Colour of the hold-radius circle for 0, 1, 2 and >= 3 holding hunters."""
LANDMARK = (40, 160, 70)
KILL_RING = (195, 230, 200)
LANDMARK_DEAD = (70, 70, 70)
DEAD_CROSS = (0, 0, 0)
BAR_TRACK = (225, 225, 225)
BAR_RUNNING = (110, 110, 110)
BAR_WON = (40, 160, 70)
BAR_LOST = (215, 35, 35)
TEXT = (90, 90, 90)

_VIEWS = ((0, 1, "TOP X-Y"), (0, 2, "SIDE X-Z"))
"""Per panel: world axis shown horizontally, world axis shown vertically, label."""


def _layout(size: int, extent: float) -> tuple[int, list[raster.Viewport]]:
    """Time-bar height and the two panel viewports of a frame of height ``size``."""
    bar = max(3, round(6 * size / 512))
    side = size - bar
    vps = [raster.Viewport(left=p * size + (size - side) // 2, top=bar, width=side, height=side,
                           lo=-extent, hi=extent) for p in range(2)]
    return bar, vps


@lru_cache(maxsize=8)
def _background(size: int, extent: float, clear_distance: float) -> np.ndarray:
    """The static part of a frame (panels, axes, clear circle, labels); read-only, copied per frame."""
    canvas = raster.new_canvas(size, 2 * size, BACKGROUND)
    _, vps = _layout(size, extent)
    text_scale = max(1, round(2 * size / 512))
    for vp, (_, _, label) in zip(vps, _VIEWS, strict=True):
        raster.axis_frame(canvas, vp, FRAME, AXES)
        cx, cy = vp.to_px(0.0, 0.0)
        raster.rings(canvas, cx, cy, clear_distance * vp.scale, CLEAR_CIRCLE)
        raster.text(canvas, vp.left + 4 * text_scale, vp.top + 3 * text_scale, label, TEXT, text_scale)
    canvas.flags.writeable = False
    return canvas


def render_aii(sim: AIISim, b: int = 0, size: int = 512) -> np.ndarray:
    """Draw slot ``b`` of an AII sim as a top view and a side view side by side (legend: module docstring).

    Args:
        sim: the batched AII core (``cg_envs.core.aii_sim.AIISim``) or any object with the same attributes.
        b: env slot to draw.
        size: frame height in pixels (>= 32); the frame is twice as wide.

    Returns:
        Shape ``(size, 2 * size, 3)`` uint8, a new array.
    """
    if int(size) != size or size < 32:
        raise ValueError(f"size must be an integer >= 32, got {size!r}")
    size = int(size)
    cfg = sim.config
    hunters = np.asarray(sim.hunter_pos[b], dtype=np.float64)  # (H, 3)
    invaders = np.asarray(sim.invader_pos[b], dtype=np.float64)  # (I, 3)
    landmarks = np.asarray(sim.landmark_pos[b], dtype=np.float64)  # (L, 3)
    alive = np.asarray(sim.landmark_alive[b], dtype=bool)  # (L,)
    t = int(sim.t[b])
    clear = float(cfg.clear_distance)
    extent = max(clear, float(getattr(cfg, "invader_spawn_max", 0.0))) + 0.16
    canvas = _background(size, extent, clear).copy()

    # holders: hunters within hold_radius of each invader, from the positions drawn
    diff = hunters[:, None, :] - invaders[None, :, :]
    holds = np.einsum("hid,hid->hi", diff, diff) <= cfg.hold_radius**2  # (H, I)
    holding = holds.any(1)  # (H,)
    n_hold = holds.sum(0)  # (I,)

    # time bar: grey while running, green once won, red once a landmark is lost
    lost = not alive.all()
    cleared = bool((np.einsum("id,id->i", invaders, invaders) > clear**2).all())
    won = not lost and (cleared or t >= cfg.max_cycles)
    bar, vps = _layout(size, extent)
    raster.time_bar(canvas, t / cfg.max_cycles, bar, BAR_LOST if lost else BAR_WON if won else BAR_RUNNING,
                    BAR_TRACK)
    text_scale = max(1, round(2 * size / 512))
    label = f"T {t}/{cfg.max_cycles}"
    w_text, _ = raster.text_size(label, text_scale)
    right = vps[1].left + vps[1].width - 1
    raster.text(canvas, right - w_text - 4 * text_scale, vps[1].top + 3 * text_scale, label, TEXT, text_scale)

    # per-entity styles, in the order landmarks, invaders, hunters
    k = size / 512
    r_hunter, r_invader, r_landmark = max(2.0, 4.0 * k), max(2.5, 5.0 * k), max(3.0, 6.0 * k)
    lw = max(1, round(2 * k))
    n_l, n_i, n_h = len(landmarks), len(invaders), len(hunters)
    every = np.concatenate([landmarks, invaders, hunters])  # (L + I + H, 3)
    colors = np.empty((len(every), 3), dtype=np.uint8)
    colors[:n_l] = np.where(alive[:, None], LANDMARK, LANDMARK_DEAD)
    colors[n_l : n_l + n_i] = INVADER
    colors[n_l + n_i :] = np.where(holding[:, None], HUNTER_HOLDING, HUNTER)
    radii = np.repeat([r_landmark, r_invader, r_hunter], [n_l, n_i, n_h])
    ring_colors = np.asarray(HOLD_RING, dtype=np.uint8)[np.minimum(n_hold, 3)]
    held = n_hold > 0

    for vp, (u, v, _) in zip(vps, _VIEWS, strict=True):  # two views
        x, y = vp.to_px(every[:, u], every[:, v])
        lx, ly = x[:n_l], y[:n_l]
        ix, iy = x[n_l : n_l + n_i], y[n_l : n_l + n_i]
        hx, hy = x[n_l + n_i :], y[n_l + n_i :]
        raster.rings(canvas, lx[alive], ly[alive], cfg.kill_radius * vp.scale, KILL_RING)
        raster.rings(canvas, ix[~held], iy[~held], cfg.hold_radius * vp.scale, HOLD_RING[0])
        raster.rings(canvas, ix[held], iy[held], cfg.hold_radius * vp.scale, ring_colors[held], thickness=lw)
        # painter's order: the top view looks down -z (high z on top), the side view along +y (low y on top)
        depth = every[:, 2] if v == 1 else -every[:, 1]
        order = np.argsort(depth, kind="stable")
        raster.discs(canvas, x[order], y[order], radii[order], colors[order])
        d, dx, dy = 0.8 * r_landmark, lx[~alive], ly[~alive]  # a cross on each destroyed landmark
        raster.lines(canvas, np.r_[dx - d, dx - d], np.r_[dy - d, dy + d], np.r_[dx + d, dx + d],
                     np.r_[dy + d, dy - d], DEAD_CROSS, thickness=lw)
        raster.rings(canvas, hx[holding], hy[holding], r_hunter + lw / 2 + 0.5, HOLDING_OUTLINE, thickness=lw)
        raster.rings(canvas, ix, iy, r_invader + lw / 2, INVADER, thickness=lw)  # visible even when held
    return canvas
