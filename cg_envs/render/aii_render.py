"""AII frames: a top view (x-y) and a side view (x-z) side by side, drawn with Pillow.

Layout of an ``(size, 2 * size, 3)`` uint8 frame: a time bar across the top rows (filled to
``t / max_cycles``); under it two square panels showing the world window ``[-e, e]`` with
``e = max(clear_distance, invader_spawn_max) + 0.16`` (4.6 for the defaults). The left panel looks down the
z axis (x to the right, y up); the right panel looks along +y (x to the right, z up). Within each panel the
discs are painted in depth order: higher z on top in the top view, smaller y (nearer) on top in the side view.
Panel titles ``top view (x-y)`` / ``side view (x-z)`` and ``t = <t>/<max_cycles>`` are written in the
panels; each panel's bottom-left corner holds a legend (entities on the left, circles on the right), drawn
under the entities so that it never hides one.

Colours (all from ``cg_envs.render.palette``, qualitative tab10 values):

* hunter: a disc, blue; a hunter holding an invader (within ``hold_radius``) cyan with a black ring. When
  the caller passes ``agent_colors`` (the CG render: one colour per hunter, by cluster) every hunter is
  drawn in its own colour and a holding hunter keeps it, with the black ring.
* invader: a red disc with a red rim drawn over everything (a held invader stays visible under its
  hunters), labelled ``I<k>``.
* hold-radius circle around each invader, by how many hunters hold it: none faint, 1 light red,
  2 dark red, >= 3 (pushed back) black and thicker.
* landmark: a green disc labelled ``L<k>`` with a faint kill-radius circle; destroyed: dark grey with a
  black cross, no kill-radius circle.
* gathering points (only when passed, e.g. the CG targets): grey diamonds labelled ``G<k>``.
* the clear-distance circle (beyond it on every invader, the threat is cleared): faint blue-grey.
* time bar: grey while running, green once won (threat cleared or ``max_cycles`` survived), red once a
  landmark is lost.

Holds and the episode status come from the sim's accessors (``holds()``, ``landmark_lost``, ``won``), so a
frame applies exactly the sim's rules. Holds are those of the positions shown (hunters within ``hold_radius``,
inclusive), so a frame always agrees with itself; the sim's own ``hold_count`` is from the start of the last
step.
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from cg_envs.render import canvas, palette
from cg_envs.render.canvas import Key

if TYPE_CHECKING:
    from cg_envs.core.aii_sim import AIISim

HUNTER = palette.AGENT
HUNTER_HOLDING = palette.AGENT_BUSY
HOLDING_OUTLINE = palette.BLACK
INVADER = palette.TARGET_TYPES["invader"][0]
LANDMARK = palette.TARGET_TYPES["landmark"][0]
GATHER = palette.TARGET_TYPES["gather"][0]
LANDMARK_DEAD = (70, 70, 70)
DEAD_CROSS = palette.BLACK
HOLD_RING = ((235, 215, 215), palette.LIGHT[palette.RED], palette.blend(palette.RED, palette.BLACK, 0.45),
             palette.BLACK)
"""Colour of the hold-radius circle for 0, 1, 2 and >= 3 holding hunters."""
KILL_RING = (195, 230, 200)
INVADER_LABEL = palette.blend(INVADER, palette.BLACK, 0.3)
LANDMARK_LABEL = palette.blend(LANDMARK, palette.BLACK, 0.3)
GATHER_LABEL = palette.blend(GATHER, palette.BLACK, 0.3)
CLEAR_CIRCLE = (200, 215, 235)

_VIEWS = ((0, 1, "top view (x-y)"), (0, 2, "side view (x-z)"))
"""Per panel: world axis shown horizontally, world axis shown vertically, title."""


def _layout(size: int, extent: float) -> tuple[int, list[canvas.Viewport]]:
    """Time-bar height and the two panel viewports of a frame of height ``size``."""
    bar = max(3, round(6 * size / 512))
    side = size - bar
    vps = [canvas.Viewport(left=p * size + (size - side) // 2, top=bar, width=side, height=side,
                           lo=-extent, hi=extent) for p in range(2)]
    return bar, vps


def legend_keys(by_cluster: bool, gathering_points: bool) -> tuple[list[Key], list[Key]]:
    """The rows of the two legends (left panel: entities; right panel: circles)."""
    if by_cluster:
        hunters = [Key("hunter, colour = its cluster", "disc", palette.CLUSTERS[:3]),
                   Key("black ring: holding an invader", "disc", (palette.CLUSTERS[0],), HOLDING_OUTLINE, 2)]
    else:
        hunters = [Key("hunter", "disc", (HUNTER,)),
                   Key("hunter holding an invader", "disc", (HUNTER_HOLDING,), HOLDING_OUTLINE, 2)]
    things = [Key("invader Ik", "disc", (INVADER,)), Key("landmark Lk", "disc", (LANDMARK,)),
              Key("landmark destroyed", "cross", (DEAD_CROSS,), width=2)]
    if gathering_points:
        things.append(Key("gathering point Gk", "diamond", (GATHER,)))
    circles = [Key("hold radius, held by 0 / 1 / 2", "ring", HOLD_RING[:3], width=2),
               Key(">= 3 hunters: pushed back", "ring", (HOLD_RING[3],), width=3),
               Key("landmark kill radius", "ring", (KILL_RING,), width=2),
               Key("clear distance", "ring", (CLEAR_CIRCLE,), width=2)]
    return hunters + things, circles


@lru_cache(maxsize=16)
def _background(size: int, extent: float, clear_distance: float, legend: bool, by_cluster: bool,
                gathering_points: bool):
    """The static part of a frame (panels, axes, clear circle, titles, legends); copied per frame."""
    image = canvas.new_image(2 * size, size)
    draw = canvas.draw_on(image)
    _, vps = _layout(size, extent)
    px = canvas.text_px(size)
    margin = round(0.4 * px)
    for vp, (_, _, title) in zip(vps, _VIEWS, strict=True):
        canvas.axis_frame(draw, vp)
        cx, cy = vp.to_px(0.0, 0.0)
        canvas.ring(draw, float(cx), float(cy), clear_distance * vp.scale, CLEAR_CIRCLE)
        canvas.text(draw, vp.left + margin, vp.top + margin, title, palette.INK, px)
    if legend:
        for vp, keys in zip(vps, legend_keys(by_cluster, gathering_points), strict=True):
            canvas.legend(draw, vp.left + margin, vp.bottom - margin, keys, round(0.85 * px), anchor="lb")
    return image


def _merge(x: list[float], y: list[float], labels: list[str]) -> list[tuple[tuple[float, float], str]]:
    """Points that fall on the same pixel, drawn once with their labels joined (``G0,G3``)."""
    spots: dict[tuple[int, int], tuple[tuple[float, float], list[str]]] = {}
    for xi, yi, label in zip(x, y, labels, strict=True):  # a few gathering points
        spots.setdefault((round(xi), round(yi)), ((xi, yi), []))[1].append(label)
    return [(xy, ",".join(names)) for xy, names in spots.values()]


def render_aii(sim: AIISim, b: int = 0, size: int = 512, *, agent_colors=None, gathering_points=None,
               legend: bool = True) -> np.ndarray:
    """Draw slot ``b`` of an AII sim as a top view and a side view side by side (legend: module docstring).

    Args:
        sim: the batched AII core (``cg_envs.core.aii_sim.AIISim``) or any object with the same attributes and
            accessors (``holds()``, ``landmark_lost``, ``won``).
        b: env slot to draw.
        size: frame height in pixels (>= 32); the frame is twice as wide.
        agent_colors: optional ``(H, 3)`` RGB, one colour per hunter (the CG render: by cluster); by
            default hunters are coloured by state (free / holding).
        gathering_points: optional ``(P, 3)`` world points drawn as grey diamonds labelled ``G<k>``.
        legend: draw the two legends.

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
    gather = np.zeros((0, 3)) if gathering_points is None else np.asarray(gathering_points, float).reshape(-1, 3)
    n_l, n_i, n_h = len(landmarks), len(invaders), len(hunters)
    if agent_colors is not None:
        agent_colors = np.asarray(agent_colors, dtype=np.uint8)
        if agent_colors.shape != (n_h, 3):
            raise ValueError(f"agent_colors must have shape ({n_h}, 3), got {agent_colors.shape}")
    t = int(sim.t[b])
    clear = float(cfg.clear_distance)
    extent = max(clear, float(getattr(cfg, "invader_spawn_max", 0.0))) + 0.16
    image = _background(size, extent, clear, bool(legend), agent_colors is not None, len(gather) > 0).copy()
    draw = canvas.draw_on(image)

    # holders: hunters within hold_radius of each invader, from the positions drawn
    holds = np.asarray(sim.holds()[b], dtype=bool)  # (H, I)
    holding = np.any(holds, axis=1)  # (H,)
    n_hold = holds.sum(0)  # (I,)

    # time bar: grey while running, green once won, red once a landmark is lost
    lost = bool(sim.landmark_lost[b])
    won = bool(sim.won[b])
    bar, vps = _layout(size, extent)
    canvas.time_bar(draw, 2 * size, t / cfg.max_cycles, bar,
                    palette.LOST if lost else palette.WON if won else palette.RUNNING)
    px = canvas.text_px(size)
    margin = round(0.4 * px)
    canvas.text(draw, vps[1].right - margin, vps[1].top + margin, f"t = {t}/{cfg.max_cycles}", palette.INK, px,
                anchor="rt")

    # per-entity styles, in the order gathering points, landmarks, invaders, hunters
    k = size / 512
    r_hunter, r_invader, r_landmark = max(2.0, 4.0 * k), max(2.5, 5.0 * k), max(3.0, 6.0 * k)
    lw = max(1, round(2 * k))
    every = np.concatenate([landmarks, invaders, hunters])  # (L + I + H, 3)
    colors = np.empty((len(every), 3), dtype=np.uint8)
    colors[:n_l] = np.where(alive[:, None], LANDMARK, LANDMARK_DEAD)
    colors[n_l : n_l + n_i] = INVADER
    if agent_colors is None:
        colors[n_l + n_i :] = np.where(holding[:, None], HUNTER_HOLDING, HUNTER)
    else:
        colors[n_l + n_i :] = agent_colors
    fills = [canvas.rgb(c) for c in colors.tolist()]
    radii = np.repeat([r_landmark, r_invader, r_hunter], [n_l, n_i, n_h]).tolist()
    ring_of = np.minimum(n_hold, 3).tolist()

    for vp, (u, v, _) in zip(vps, _VIEWS, strict=True):  # two views
        x, y = (a.tolist() for a in vp.to_px(every[:, u], every[:, v]))
        gx, gy = (a.tolist() for a in vp.to_px(gather[:, u], gather[:, v]))
        # Pillow draws one shape per call: loops below run over the few dozen entities of one frame
        for (x0, y0), names in _merge(gx, gy, [f"G{j}" for j in range(len(gather))]):
            canvas.diamond(draw, x0, y0, r_landmark, GATHER)
            canvas.text(draw, x0 + r_landmark + 1, y0 + r_landmark, names, GATHER_LABEL, px, "lt")
        for j in range(n_l):
            if alive[j]:
                canvas.ring(draw, x[j], y[j], cfg.kill_radius * vp.scale, KILL_RING)
        for j in range(n_i):
            c = n_l + j
            canvas.ring(draw, x[c], y[c], cfg.hold_radius * vp.scale, HOLD_RING[ring_of[j]],
                        width=1 if ring_of[j] == 0 else lw if ring_of[j] < 3 else lw + 1)
        # painter's order: the top view looks down -z (high z on top), the side view along +y (low y on top)
        depth = every[:, 2] if v == 1 else -every[:, 1]
        for j in np.argsort(depth, kind="stable").tolist():
            canvas.disc(draw, x[j], y[j], radii[j], fills[j])
        for j in np.flatnonzero(~alive).tolist():
            canvas.cross(draw, x[j], y[j], 0.8 * r_landmark, DEAD_CROSS, lw)
        for j in np.flatnonzero(holding).tolist():
            c = n_l + n_i + j
            canvas.ring(draw, x[c], y[c], r_hunter + lw + 0.5, HOLDING_OUTLINE, width=lw)
        hold_px = cfg.hold_radius * vp.scale
        for j in range(n_i):
            c = n_l + j
            canvas.ring(draw, x[c], y[c], r_invader + lw / 2, INVADER, width=lw)  # visible even when held
            canvas.text(draw, x[c] + 0.72 * hold_px + 1, y[c] - 0.72 * hold_px, f"I{j}", INVADER_LABEL, px,
                        "lb")
        if v == 1:  # landmarks share one height by the rules: labelled in the top view only
            for j in range(n_l):
                canvas.text(draw, x[j] + r_landmark + 1, y[j] - r_landmark, f"L{j}",
                            LANDMARK_LABEL if alive[j] else LANDMARK_DEAD, px, "lb")
    return canvas.to_array(image)
