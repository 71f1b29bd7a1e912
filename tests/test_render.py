"""Renderers: frame shapes, entity colours where entities are, legends, labels, the shared palette, speed-safe
caching (determinism), the graph panel and the dashboard."""

from __future__ import annotations

import itertools
import subprocess
import sys

import numpy as np
import pytest

from cg_envs.core.aii_sim import AIIConfig, AIISim
from cg_envs.core.hct_sim import HCTConfig, HCTSim
from cg_envs.render import aii_render, canvas, hct_render, palette, render_aii, render_hct
from cg_envs.render.human import close_window, show_frame


def _has(frame: np.ndarray, color) -> bool:
    """Whether any pixel of ``frame`` has exactly ``color``."""
    return bool((frame == np.asarray(color, dtype=np.uint8)).all(-1).any())


def _near(frame: np.ndarray, color, tol: float = 45.0) -> bool:
    """Whether some pixel of ``frame`` is within ``tol`` (RGB distance) of ``color``: antialiased text."""
    diff = frame.astype(np.float64) - np.asarray(color, dtype=np.float64)
    return bool((np.sqrt((diff**2).sum(-1)) <= tol).any())


def _pixel(frame: np.ndarray, x: float, y: float) -> tuple[int, int, int]:
    """The colour of the pixel whose centre is nearest to pixel coordinates ``(x, y)``."""
    return tuple(int(c) for c in frame[int(round(y)), int(round(x))])


def _patch(frame: np.ndarray, x: float, y: float, half: int) -> np.ndarray:
    """The square of pixels within ``half`` of pixel ``(x, y)``."""
    r, c = int(round(y)), int(round(x))
    return frame[max(r - half, 0) : r + half + 1, max(c - half, 0) : c + half + 1]


# --------------------------------------------------------------------------------------------- AII
def _aii_scene(**kwargs) -> AIISim:
    """A one-slot AII sim (3 hunters, 2 invaders, 3 landmarks) with every entity placed by hand, far apart."""
    sim = AIISim(AIIConfig(n_hunters=3, n_invaders=2, n_landmarks=3), n_envs=1)
    sim.reset(seed=0)
    sim.hunter_pos[0] = [[0.0, 0.0, 0.0], [-2.0, 2.0, 1.0], [-2.0, -2.0, -1.0]]
    sim.invader_pos[0] = [[3.0, 0.0, 1.5], [0.0, 3.0, -1.5]]
    sim.landmark_pos[0] = [[2.0, -2.0, 0.0], [-3.0, 0.0, 0.0], [-1.0, -3.0, 0.0]]
    for name, value in kwargs.items():
        getattr(sim, name)[0] = value
    return sim


def _aii_px(world_u: float, world_v: float, panel: int, size: int = 512) -> tuple[float, float]:
    """Pixel centre of a world point in the top (0) or side (1) panel of an AII frame."""
    _, vps = aii_render._layout(size, 4.6)
    return vps[panel].to_px(world_u, world_v)


def test_aii_frame_shape_and_dtype():
    sim = AIISim(n_envs=2)
    sim.reset(seed=1)
    frame = render_aii(sim, 1)
    assert frame.shape == (512, 1024, 3) and frame.dtype == np.uint8
    assert render_aii(sim, 0, size=128).shape == (128, 256, 3)
    assert frame.flags.writeable and frame.flags.c_contiguous
    frame[:] = 0  # a fresh frame: writing to it leaves the cached background alone
    assert not np.array_equal(render_aii(sim, 1), frame)


def test_aii_entities_drawn_where_they_are_in_both_panels():
    frame = render_aii(_aii_scene(), legend=False)
    assert _pixel(frame, *_aii_px(0.0, 0.0, 0)) == aii_render.HUNTER
    assert _pixel(frame, *_aii_px(0.0, 0.0, 1)) == aii_render.HUNTER
    # the invader at (3, 0, 1.5): at (3, 0) in the top view, at (3, 1.5) in the side view
    assert _pixel(frame, *_aii_px(3.0, 0.0, 0)) == aii_render.INVADER
    assert _pixel(frame, *_aii_px(3.0, 1.5, 1)) == aii_render.INVADER
    assert _pixel(frame, *_aii_px(2.0, -2.0, 0)) == aii_render.LANDMARK
    assert _pixel(frame, *_aii_px(2.0, 2.0, 0)) == palette.BACKGROUND  # nothing there


def test_aii_top_view_paints_higher_entity_on_top():
    sim = _aii_scene(hunter_pos=[[0.0, 0.0, 0.0], [0.0, 0.0, 0.5], [-2.0, -2.0, -1.0]],
                     landmark_pos=[[0.0, 0.0, 1.0], [-3.0, 0.0, 0.0], [-1.0, -3.0, 0.0]])
    frame = render_aii(sim)
    assert _pixel(frame, *_aii_px(0.0, 0.0, 0)) == aii_render.LANDMARK  # z = 1 above the hunters
    assert _pixel(frame, *_aii_px(0.0, 0.5, 1)) == aii_render.HUNTER  # side view: the hunter at z = 0.5


def test_aii_holding_hunter_is_highlighted():
    free = render_aii(_aii_scene(), legend=False)
    held = render_aii(_aii_scene(invader_pos=[[0.2, 0.0, 0.0], [0.0, 3.0, -1.5]]), legend=False)  # 0.2 <= 0.3
    centre = _aii_px(0.0, 0.0, 0)
    assert _pixel(free, *centre) == aii_render.HUNTER
    assert _pixel(held, *centre) == aii_render.HUNTER_HOLDING
    assert _has(_patch(held, *centre, 8), aii_render.HOLDING_OUTLINE)
    assert not _has(_patch(free, *centre, 8), aii_render.HOLDING_OUTLINE)
    assert _has(held, aii_render.HOLD_RING[1]) and not _has(free, aii_render.HOLD_RING[1])


def test_aii_hold_ring_colour_follows_hold_count():
    ix, iy = _aii_px(3.0, 0.0, 0)
    hold = AIIConfig().hold_radius * aii_render._layout(512, 4.6)[1][0].scale
    far = [[-2.0, -2.0, -1.0]] * 3
    near = [[2.8, 0.0, 1.5], [3.2, 0.0, 1.5], [3.0, 0.1, 1.5]]  # all within 0.3 of the first invader
    for n in range(4):  # 0, 1, 2, 3 holders
        frame = render_aii(_aii_scene(hunter_pos=near[:n] + far[n:]), legend=False)
        top_of_ring = _patch(frame, ix, iy - hold, 2)
        assert [_has(top_of_ring, c) for c in aii_render.HOLD_RING] == [m == n for m in range(4)], n


def test_aii_destroyed_landmark_differs_from_alive():
    alive = render_aii(_aii_scene())
    dead_scene = _aii_scene(landmark_alive=[False, True, True])
    dead_scene.t[0] = 10
    dead = render_aii(dead_scene)
    x, y = _aii_px(2.0, -2.0, 0)
    assert not np.array_equal(_patch(alive, x, y, 3), _patch(dead, x, y, 3))
    assert not _has(_patch(dead, x, y, 3), aii_render.LANDMARK)
    assert _has(_patch(dead, x, y, 3), aii_render.LANDMARK_DEAD) and _has(_patch(dead, x, y, 3), palette.BLACK)
    assert _has(dead[: aii_render._layout(512, 4.6)[0]], palette.LOST)  # the time bar says lost


def test_aii_time_bar_follows_the_sims_win_and_loss_rules():
    bar = aii_render._layout(512, 4.6)[0]
    sim = _aii_scene(invader_pos=[[4.5, 0.0, 0.0], [0.0, -4.5, 1.0]])  # both beyond the clear distance 4.44
    sim.t[0] = 30
    assert sim.threat_cleared[0] and sim.won[0]
    assert _has(render_aii(sim)[:bar], palette.WON)
    sim.invader_pos[0, 1] = [0.0, -4.4, 0.0]  # one back inside: running
    assert not sim.won[0] and _has(render_aii(sim)[:bar], palette.RUNNING)
    sim.t[0] = sim.config.max_cycles  # survived
    assert sim.won[0] and _has(render_aii(sim)[:bar], palette.WON)
    sim.landmark_alive[0, 2] = False  # a lost landmark beats both
    assert sim.landmark_lost[0] and not sim.won[0]
    frame = render_aii(sim)
    assert _has(frame[:bar], palette.LOST) and not _has(frame[:bar], palette.WON)


def test_aii_time_bar_grows_and_states_differ():
    sim = AIISim(n_envs=1)
    sim.reset(seed=2)
    before = render_aii(sim)
    rng = np.random.default_rng(0)
    for _ in range(10):
        sim.step(rng.uniform(-1, 1, (1, sim.n_agents, 3)))
    after = render_aii(sim)
    assert not np.array_equal(before, after)
    bar = aii_render._layout(512, 4.6)[0]
    assert not _has(before[:bar], palette.RUNNING) and _has(after[:bar], palette.RUNNING)
    filled = (after[0] == np.asarray(palette.RUNNING, np.uint8)).all(-1).sum()
    assert filled == round(10 / sim.config.max_cycles * 1024)


def test_aii_agent_colors_paint_each_hunter_and_keep_the_holding_ring():
    colors = palette.cluster_colors(3)  # blue, orange, purple
    sim = _aii_scene(invader_pos=[[-1.8, 2.0, 1.0], [0.0, 3.0, -1.5]])  # hunter 1 holds invader 0
    frame = render_aii(sim, agent_colors=colors, legend=False)
    assert _pixel(frame, *_aii_px(0.0, 0.0, 0)) == tuple(colors[0])
    assert _pixel(frame, *_aii_px(-2.0, -2.0, 0)) == tuple(colors[2])
    assert _pixel(frame, *_aii_px(-2.0, -1.0, 1)) == tuple(colors[2])  # side view: (x, z)
    holder = _aii_px(-2.0, 2.0, 0)  # held, so still drawn in its cluster colour, with the black ring
    assert _has(_patch(frame, *holder, 2), colors[1]) and not _has(frame, aii_render.HUNTER_HOLDING)
    assert _has(_patch(frame, *holder, 8), aii_render.HOLDING_OUTLINE)
    with pytest.raises(ValueError, match="agent_colors"):
        render_aii(sim, agent_colors=colors[:2])


def test_aii_targets_are_labelled_and_gathering_points_drawn():
    plain = render_aii(_aii_scene(), legend=False)
    with_points = render_aii(_aii_scene(), legend=False, gathering_points=[[1.0, 1.0, 0.0]])
    assert _pixel(with_points, *_aii_px(1.0, 1.0, 0)) == aii_render.GATHER
    assert _pixel(plain, *_aii_px(1.0, 1.0, 0)) == palette.BACKGROUND
    # "I0" to the upper right of invader 0, outside its hold ring; "L0" to the upper right of landmark 0
    ix, iy = _aii_px(3.0, 0.0, 0)
    hold = AIIConfig().hold_radius * aii_render._layout(512, 4.6)[1][0].scale
    label = plain[int(iy - hold - 12) : int(iy - 0.5 * hold), int(ix + 0.5 * hold) : int(ix + hold + 20)]
    assert _near(label, aii_render.INVADER_LABEL)
    lx, ly = _aii_px(2.0, -2.0, 0)
    assert _near(plain[int(ly - 20) : int(ly), int(lx) : int(lx + 25)], aii_render.LANDMARK_LABEL)


def _aii_legend_boxes(size: int, by_cluster: bool, points: bool) -> list[tuple[int, int, int, int]]:
    """Where the two legends of an AII frame lie, ``(left, top, right, bottom)``, from the module's layout."""
    _, vps = aii_render._layout(size, 4.6)
    px = canvas.text_px(size)
    boxes = []
    for vp, keys in zip(vps, aii_render.legend_keys(by_cluster, points), strict=True):
        w, h = canvas.legend_size(keys, round(0.85 * px))
        left, bottom = vp.left + round(0.4 * px), vp.bottom - round(0.4 * px)
        boxes.append((left, bottom - h, left + w - 1, bottom))
    return boxes


def test_aii_legend_is_drawn_and_names_its_colours():
    sim = _aii_scene(hunter_pos=[[0.0, 0.0, 0.0]] * 3)  # nothing near the corners
    frame = render_aii(sim)
    bare = render_aii(sim, legend=False)
    entities, circles = _aii_legend_boxes(512, False, False)
    box = frame[entities[1] : entities[3] + 1, entities[0] : entities[2] + 1]
    assert not np.array_equal(box, bare[entities[1] : entities[3] + 1, entities[0] : entities[2] + 1])
    for color in (aii_render.HUNTER, aii_render.HUNTER_HOLDING, aii_render.INVADER, aii_render.LANDMARK,
                  palette.INK, palette.LEGEND_FILL):
        assert _has(box, color), color
    box = frame[circles[1] : circles[3] + 1, circles[0] : circles[2] + 1]
    for color in aii_render.HOLD_RING:
        assert _has(box, color), color
    # by cluster: the hunter row shows cluster colours, the holding row no longer shows the free-state cyan
    coloured = render_aii(sim, agent_colors=palette.cluster_colors(3)[[0, 0, 0]])
    entities = _aii_legend_boxes(512, True, False)[0]
    box = coloured[entities[1] : entities[3] + 1, entities[0] : entities[2] + 1]
    assert _has(box, palette.CLUSTERS[1]) and _has(box, palette.CLUSTERS[2])
    assert not _has(box, aii_render.HUNTER_HOLDING)


def test_aii_frames_are_deterministic_whatever_was_drawn_before():
    sim = _aii_scene()
    first = render_aii(sim)
    render_aii(_aii_scene(landmark_alive=[False, False, True]), agent_colors=palette.cluster_colors(3))
    render_aii(sim, size=200)
    assert np.array_equal(render_aii(sim), first)


def test_aii_rejects_bad_size():
    with pytest.raises(ValueError, match="size"):
        render_aii(_aii_scene(), size=8)


# --------------------------------------------------------------------------------------------- HCT
def _hct_scene(dim: int = 2) -> HCTSim:
    """A one-slot HCT sim (6 workers, 2 cargos) with every entity placed by hand."""
    sim = HCTSim(HCTConfig(n_workers=6, n_cargos=2, dim=dim, weight_fraction=1.0), n_envs=1)
    sim.reset(seed=0)
    pad = [0.0] * (dim - 2)
    with_pad = lambda a: np.concatenate([np.asarray(a, float), np.tile(pad, (len(a), 1))], axis=1)  # noqa: E731
    sim.worker_pos[0] = with_pad([[0.0, 0.0], [0.5, 0.5], [0.5, 0.9], [-0.5, -0.5], [-1.0, 0.0], [1.0, 0.2]])
    sim.alive[0] = [True, True, False, True, True, True]
    sim.attached_to[0] = [-1, -1, -1, -1, 0, -1]
    sim.cargo_pos[0] = with_pad([[-1.0, 0.0], [1.0, 0.0]])
    sim.cargo_weight[0] = [4, 9]
    sim.cargo_count[0] = [1, 0]
    sim.dest_pos[0] = with_pad([[0.0, 1.0], [0.0, -1.0]])
    sim.t[0] = 5
    return sim


def _hct_px(u: float, v: float, size: int = 512) -> tuple[float, float]:
    _, vp = hct_render._layout(size, 1.7)
    return vp.to_px(u, v)


@pytest.mark.parametrize("dim", [2, 3])
def test_hct_frame_shape_and_worker_colours(dim):
    sim = _hct_scene(dim)
    frame = render_hct(sim)
    assert frame.shape == (512, 512, 3) and frame.dtype == np.uint8
    assert render_hct(sim, size=200).shape == (200, 200, 3)
    assert _pixel(frame, *_hct_px(0.0, 0.0)) == hct_render.WORKER
    assert _pixel(frame, *_hct_px(0.5, 0.9)) == palette.BACKGROUND  # destroyed: not drawn
    sim.alive[0, 2] = True
    assert _pixel(render_hct(sim), *_hct_px(0.5, 0.9)) == hct_render.WORKER
    attached = _hct_px(-1.0, 0.0)  # attached worker, over its cargo, with a black ring
    assert _pixel(frame, *attached) == hct_render.WORKER_ATTACHED
    assert _has(_patch(frame, *attached, 4), hct_render.ATTACHED_OUTLINE)


def test_hct_cargo_fill_destination_and_delivery():
    sim = _hct_scene()
    frame = render_hct(sim, legend=False)
    x, y = _hct_px(0.0, -1.0)
    ring_r = hct_render.DEST_RADIUS * hct_render._layout(512, 1.7)[1].scale
    assert _has(_patch(frame, x + ring_r, y, 1), hct_render.DEST)  # destination ring of cargo 1
    assert _pixel(frame, *_hct_px(1.0, 0.0)) == hct_render.CARGO_TINT  # 0 of 9 carriers: empty
    sim.cargo_count[0, 1] = 9  # full: the fill covers the whole square
    assert _pixel(render_hct(sim, legend=False), *_hct_px(1.0, 0.0)) == hct_render.CARGO
    sim.cargo_count[0, 0] = 0
    sim.cargo_delivered[0] = [False, True]
    sim.attached_to[0] = -1
    delivered = render_hct(sim, legend=False)
    assert _pixel(delivered, *_hct_px(1.0, 0.0)) == palette.blend(hct_render.CARGO, palette.BACKGROUND,
                                                                  hct_render.DIM)
    assert not _has(delivered, hct_render.CARGO)
    assert _has(delivered, hct_render.ROUTE)  # cargo 0's route is still drawn
    sim.cargo_delivered[0] = True
    assert not _has(render_hct(sim, legend=False), hct_render.ROUTE)


def test_hct_time_bar_colours():
    sim = _hct_scene()
    bar = hct_render._layout(512, 1.7)[0]
    assert _has(render_hct(sim)[:bar], palette.RUNNING)
    sim.t[0] = 150
    assert sim.lost[0] and _has(render_hct(sim)[:bar], palette.LOST)
    sim.cargo_delivered[0] = True
    assert sim.won[0] and not sim.lost[0] and _has(render_hct(sim)[:bar], palette.WON)


def test_hct_agent_colors_labels_and_gathering_point():
    sim = _hct_scene()
    colors = palette.cluster_colors(6)
    frame = render_hct(sim, agent_colors=colors, gathering_points=[[0.0, -0.5]], legend=False)
    assert _pixel(frame, *_hct_px(0.0, 0.0)) == tuple(colors[0])
    assert _pixel(frame, *_hct_px(1.0, 0.2)) == tuple(colors[5])
    assert _pixel(frame, *_hct_px(-1.0, 0.0)) == tuple(colors[4])  # attached: its cluster colour, ringed
    assert _pixel(frame, *_hct_px(0.0, -0.5)) == hct_render.GATHER
    # "C1 0/9" above cargo 1 and "D0" to the upper right of destination 0
    cx, cy = _hct_px(1.0, 0.0)
    assert _near(frame[int(cy - 40) : int(cy - 12), int(cx - 30) : int(cx + 30)], hct_render.CARGO_SHADE)
    dx, dy = _hct_px(0.0, 1.0)
    assert _near(frame[int(dy - 30) : int(dy), int(dx) : int(dx + 40)], hct_render.DEST_LABEL)
    with pytest.raises(ValueError, match="agent_colors"):
        render_hct(sim, agent_colors=colors[:3])


def test_hct_legend_band_along_the_bottom():
    sim = _hct_scene()
    frame, bare = render_hct(sim), render_hct(sim, legend=False)
    band = slice(430, 505), slice(8, 505)
    assert not np.array_equal(frame[band], bare[band])
    for color in (hct_render.WORKER, hct_render.WORKER_ATTACHED, hct_render.CARGO_SHADE, hct_render.DEST,
                  hct_render.ROUTE, palette.INK):
        assert _has(frame[band], color), color
    assert np.array_equal(frame[:400], bare[:400])  # nothing of the legend elsewhere


def test_hct_renders_the_real_sim_deterministically():
    sim = HCTSim(n_envs=2)
    sim.reset(seed=0)
    frame = render_hct(sim, 1)
    assert frame.shape == (512, 512, 3) and frame.dtype == np.uint8
    assert _has(frame, hct_render.WORKER)
    render_hct(sim, 0, agent_colors=palette.cluster_colors(sim.n_agents))
    assert np.array_equal(render_hct(sim, 1), frame)


# --------------------------------------------------------------------------------------------- palette
def test_palette_cluster_and_target_colours_are_distinct():
    first = [tuple(c) for c in palette.cluster_colors(7)]
    targets = {palette.target_color(n) for n in ("invader_0", "landmark_0", "gather_0", "cargo_1", "dest_1")}
    assert not set(first) & targets  # agents never share a colour with a target
    colours = first + sorted(targets)
    gaps = [np.linalg.norm(np.subtract(a, b)) for a, b in itertools.combinations(colours, 2)]
    assert min(gaps) > 60  # far apart in RGB: no near-identical pinks
    assert len(set(map(tuple, palette.cluster_colors(14)))) == 14
    assert np.array_equal(palette.cluster_colors(16)[14:], palette.cluster_colors(2))  # then cycles


def test_palette_target_names():
    names = ["invader_0", "landmark_12", "gather_3", "cargo_1", "dest_1"]
    assert [palette.target_label(n) for n in names] == ["I0", "L12", "G3", "C1", "D1"]
    assert palette.target_colors(names).shape == (5, 3)
    assert palette.target_color("cargo_0") == palette.target_color("invader_4") == palette.RED
    with pytest.raises(ValueError, match="unknown target type"):
        palette.target_label("robot_0")


# --------------------------------------------------------------------------------------------- canvas
def test_canvas_shapes_clip_and_skip_non_finite():
    image = canvas.new_image(60, 40, (0, 0, 0))
    draw = canvas.draw_on(image)
    canvas.disc(draw, -3.0, 5.0, 10.0, (255, 0, 0))
    canvas.disc(draw, 58.0, 39.0, 10.0, (255, 0, 0))
    canvas.disc(draw, np.nan, 10.0, 5.0, (0, 255, 0))
    canvas.ring(draw, 30.0, 20.0, np.inf, (0, 255, 0))
    canvas.text(draw, np.nan, 0.0, "X", (0, 255, 0), 10)
    frame = canvas.to_array(image)
    assert frame.shape == (40, 60, 3) and frame.dtype == np.uint8
    assert tuple(frame[5, 0]) == (255, 0, 0) and tuple(frame[39, 59]) == (255, 0, 0)
    assert tuple(frame[20, 30]) == (0, 0, 0) and not _has(frame, (0, 255, 0))


def test_canvas_text_anchors_and_time_bar():
    image = canvas.new_image(100, 40, (0, 0, 0))
    draw = canvas.draw_on(image)
    w, h = canvas.text_size("t = 12", 12)
    assert w > 10 and 5 < h <= 12
    canvas.text(draw, 99, 39, "t = 12", (255, 255, 255), 12, anchor="rb")
    frame = canvas.to_array(image)
    ink = np.argwhere((frame > 0).any(-1))
    assert ink[:, 0].max() <= 39 and ink[:, 1].max() <= 99
    assert ink[:, 0].min() >= 39 - h and ink[:, 1].min() >= 99 - w  # the ink sits in its box at the corner
    canvas.time_bar(draw, 100, 0.25, 3, (1, 1, 1))
    frame = canvas.to_array(image)
    assert tuple(frame[0, 24]) == (1, 1, 1) and tuple(frame[2, 25]) == palette.AXES


def test_canvas_legend_box_matches_its_size():
    keys = [canvas.Key("alpha", "disc", ((255, 0, 0),)), canvas.Key("beta", "ring", ((0, 0, 255),), width=2),
            canvas.Key("gamma delta", "square", ((0, 255, 0),), (0, 0, 0))]
    image = canvas.new_image(200, 100, (0, 0, 0))
    box = canvas.legend(canvas.draw_on(image), 10, 90, keys, 11, anchor="lb")
    w, h = canvas.legend_size(keys, 11)
    assert box == (10, 90 - h, 10 + w - 1, 89)
    frame = canvas.to_array(image)
    inside = frame[box[1] : box[3] + 1, box[0] : box[2] + 1]
    assert all(_has(inside, c) for c in ((255, 0, 0), (0, 0, 255), (0, 255, 0), palette.INK))
    assert not (frame[: box[1]] > 0).any()  # nothing drawn above the box
    flowing = canvas.legend_size(keys, 11, max_width=400)
    assert flowing[1] < h and flowing[0] > w  # one row instead of three
    with pytest.raises(ValueError, match="shape"):
        canvas.legend(canvas.draw_on(image), 0, 0, [canvas.Key("x", "star", ((1, 1, 1),))], 11)


# --------------------------------------------------------------------------------------------- CG pictures
def test_graph_panel_colours_agents_clusters_and_targets():
    graph_render = pytest.importorskip("cg_agent.graph_render")
    names = ["invader_0", "invader_1", "landmark_0", "gather_0"]
    cluster_of, target_of = np.array([0, 1, 1, 2]), np.array([3, 0, 2])
    panel = graph_render.graph_panel(cluster_of, target_of, names, 300, alive=np.array([True, True, False, True]))
    assert panel.shape == (300, 360, 3) and panel.dtype == np.uint8
    for color in palette.cluster_colors(3):
        assert _has(panel, color)
    for name in names:
        assert _has(panel, palette.target_color(name))
    assert not np.array_equal(panel, graph_render.graph_panel(cluster_of, target_of[[1, 0, 2]], names, 300))
    assert np.array_equal(panel, graph_render.graph_panel(cluster_of, target_of, names, 300,
                                                          alive=np.array([True, True, False, True])))


def test_scene_and_graph_panel_share_the_cluster_colours():
    """A hunter in the scene has the colour of its node in the graph panel."""
    graph_render = pytest.importorskip("cg_agent.graph_render")
    cluster_of = np.array([2, 0, 1])
    scene = render_aii(_aii_scene(), agent_colors=palette.cluster_colors(3)[cluster_of], legend=False)
    panel = graph_render.graph_panel(cluster_of, np.array([0, 1, 2]), ["invader_0", "invader_1", "landmark_0"],
                                     512)
    hunter_0 = _pixel(scene, *_aii_px(0.0, 0.0, 0))
    assert hunter_0 == tuple(palette.CLUSTERS[2])
    # agent 0 is the topmost node of the agents column: the first cluster-coloured pixel down that column
    column = panel[:, round(0.12 * 360)]
    known = {tuple(int(v) for v in c) for c in palette.cluster_colors(3)}
    first = next(tuple(int(v) for v in p) for p in column if tuple(int(v) for v in p) in known)
    assert first == hunter_0


def test_dashboard_uses_the_palette(tmp_path):
    pytest.importorskip("matplotlib")
    graph_render = pytest.importorskip("cg_agent.graph_render")
    from PIL import Image

    rng = np.random.default_rng(0)
    names = [f"invader_{k}" for k in range(3)] + [f"landmark_{k}" for k in range(2)] + ["gather_0"]
    history = {"cluster_of": rng.integers(0, 4, (30, 6)), "target_of": rng.integers(0, 6, (30, 4)),
               "decisions": [0, 10, 20]}
    path = tmp_path / "dash.png"
    graph_render.dashboard_png(history, names, str(path), title="test")
    pixels = np.asarray(Image.open(path).convert("RGB"))
    for color in palette.cluster_colors(4):
        assert _has(pixels, color), color
    for kind in ("invader", "landmark", "gather"):
        assert _has(pixels, palette.TARGET_TYPES[kind][0]), kind


# ------------------------------------------------------------------------------------- human and imports
def test_show_frame_is_harmless_under_agg():
    plt = pytest.importorskip("matplotlib.pyplot")
    plt.switch_backend("agg")
    n_figs = len(plt.get_fignums())
    frame = render_aii(_aii_scene(), size=64)
    assert show_frame(frame, None, title="aii_v0") is None
    assert len(plt.get_fignums()) == n_figs
    close_window(None)


@pytest.mark.filterwarnings("ignore:.*non-interactive:UserWarning")
def test_show_frame_reuses_and_reopens_its_window(monkeypatch):
    plt = pytest.importorskip("matplotlib.pyplot")
    from cg_envs.render import human

    plt.switch_backend("agg")
    monkeypatch.setattr(human, "_interactive_backend", lambda _plt: True)  # drive the window code under Agg
    frame = np.zeros((32, 64, 3), dtype=np.uint8)
    window = show_frame(frame, None, title="render-test")
    again = show_frame(frame + 1, window, title="render-test")
    assert again is window and (window.image.get_array() == 1).all()
    resized = show_frame(np.zeros((16, 16, 3), dtype=np.uint8), window, title="render-test")
    assert resized.image.get_array().shape == (16, 16, 3)
    close_window(resized)
    assert not plt.fignum_exists(resized.figure.number)
    reopened = show_frame(frame, resized, title="render-test")
    assert reopened is not resized
    close_window(reopened)


def test_show_frame_without_matplotlib_names_the_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)
    with pytest.raises(ImportError, match="pip install matplotlib"):
        show_frame(np.zeros((8, 8, 3), dtype=np.uint8))


def test_drawing_without_pillow_names_the_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "PIL", None)
    canvas.font.cache_clear()
    aii_render._background.cache_clear()
    with pytest.raises(ImportError, match="pip install pillow"):
        render_aii(_aii_scene())


def test_importing_the_envs_and_renderers_pulls_no_drawing_library():
    code = ("import sys, cg_envs, cg_envs.render, cg_envs.aii_v0, cg_envs.hct_v0; "
            "assert not {'matplotlib', 'torch', 'PIL', 'imageio'} & set(sys.modules), "
            "sorted({'matplotlib', 'torch', 'PIL', 'imageio'} & set(sys.modules))")
    subprocess.run([sys.executable, "-c", code], check=True)
