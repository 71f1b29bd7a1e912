"""Renderers: frame shapes, entity colours where entities are, state-dependent styles, safe clipping."""

from __future__ import annotations

import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from cg_envs.core.aii_sim import AIIConfig, AIISim
from cg_envs.render import aii_render, hct_render, raster, render_aii, render_hct
from cg_envs.render.human import close_window, show_frame


def _has(frame: np.ndarray, color) -> bool:
    """Whether any pixel of ``frame`` has exactly ``color``."""
    return bool((frame == np.asarray(color, dtype=np.uint8)).all(-1).any())


def _pixel(frame: np.ndarray, x: float, y: float) -> tuple[int, int, int]:
    """The colour of the pixel whose centre is nearest to pixel coordinates ``(x, y)``."""
    return tuple(int(c) for c in frame[int(round(y)), int(round(x))])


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
    assert frame.flags.writeable  # a fresh frame, not the cached background


def test_aii_hunter_at_origin_drawn_at_both_panel_centres():
    frame = render_aii(_aii_scene())
    assert _pixel(frame, *_aii_px(0.0, 0.0, 0)) == aii_render.HUNTER
    assert _pixel(frame, *_aii_px(0.0, 0.0, 1)) == aii_render.HUNTER
    # the invader at (3, 0, 1.5): at (3, 0) in the top view, at (3, 1.5) in the side view
    assert _pixel(frame, *_aii_px(3.0, 0.0, 0)) == aii_render.INVADER
    assert _pixel(frame, *_aii_px(3.0, 1.5, 1)) == aii_render.INVADER
    assert _pixel(frame, *_aii_px(2.0, -2.0, 0)) == aii_render.LANDMARK


def test_aii_top_view_paints_higher_entity_on_top():
    sim = _aii_scene(hunter_pos=[[0.0, 0.0, 0.0], [0.0, 0.0, 0.5], [-2.0, -2.0, -1.0]],
                     landmark_pos=[[0.0, 0.0, 1.0], [-3.0, 0.0, 0.0], [-1.0, -3.0, 0.0]])
    frame = render_aii(sim)
    assert _pixel(frame, *_aii_px(0.0, 0.0, 0)) == aii_render.LANDMARK  # z = 1 above the hunters
    assert _pixel(frame, *_aii_px(0.0, 0.5, 1)) == aii_render.HUNTER  # side view: the hunter at z = 0.5


def test_aii_holding_hunter_is_highlighted():
    free = render_aii(_aii_scene())
    held_scene = _aii_scene(invader_pos=[[0.2, 0.0, 0.0], [0.0, 3.0, -1.5]])  # 0.2 <= hold_radius 0.3
    held = render_aii(held_scene)
    centre = _aii_px(0.0, 0.0, 0)
    assert _pixel(free, *centre) == aii_render.HUNTER
    assert _pixel(held, *centre) == aii_render.HUNTER_HOLDING
    assert _has(held, aii_render.HOLDING_OUTLINE) and not _has(free, aii_render.HOLDING_OUTLINE)
    assert _has(held, aii_render.HOLD_RING[1]) and not _has(free, aii_render.HOLD_RING[1])


def test_aii_hold_ring_colour_follows_hold_count():
    three = [[2.8, 0.0, 1.5], [3.2, 0.0, 1.5], [3.0, 0.1, 1.5]]  # all within 0.3 of the first invader
    frame = render_aii(_aii_scene(hunter_pos=three))
    assert _has(frame, aii_render.HOLD_RING[3])
    assert not _has(frame, aii_render.HOLD_RING[1]) and not _has(frame, aii_render.HOLD_RING[2])
    two = [[2.8, 0.0, 1.5], [3.2, 0.0, 1.5], [-2.0, -2.0, -1.0]]
    frame = render_aii(_aii_scene(hunter_pos=two))
    assert _has(frame, aii_render.HOLD_RING[2]) and not _has(frame, aii_render.HOLD_RING[3])


def test_aii_destroyed_landmark_differs_from_alive():
    alive = render_aii(_aii_scene())
    dead_scene = _aii_scene(landmark_alive=[False, True, True])
    dead_scene.t[0] = 10
    dead = render_aii(dead_scene)
    x, y = _aii_px(2.0, -2.0, 0)
    patch = (slice(int(y) - 3, int(y) + 4), slice(int(x) - 3, int(x) + 4))
    assert not (alive[patch] == dead[patch]).all()
    assert not _has(dead[patch], aii_render.LANDMARK) and _has(dead[patch], aii_render.LANDMARK_DEAD)
    assert _has(dead[: aii_render._layout(512, 4.6)[0]], aii_render.BAR_LOST)  # the time bar says lost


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
    assert not _has(before[:bar], aii_render.BAR_RUNNING) and _has(after[:bar], aii_render.BAR_RUNNING)


def test_aii_rejects_bad_size():
    with pytest.raises(ValueError, match="size"):
        render_aii(_aii_scene(), size=8)


# --------------------------------------------------------------------------------------------- HCT
def _hct_standin(dim: int = 2) -> SimpleNamespace:
    """An object with HCTSim's rendering attributes: 6 workers, 2 cargos, hand-placed."""
    pad = [0.0] * (dim - 2)
    worker = np.array([[0.0, 0.0], [0.5, 0.5], [0.5, 0.9], [-0.5, -0.5], [-1.0, 0.0], [1.0, 0.2]])
    cargo = np.array([[-1.0, 0.0], [1.0, 0.0]])
    dest = np.array([[0.0, 1.0], [0.0, -1.0]])
    with_pad = lambda a: np.concatenate([a, np.tile(pad, (len(a), 1))], axis=1)[None]  # noqa: E731
    return SimpleNamespace(
        worker_pos=with_pad(worker),
        alive=np.array([[True, True, False, True, True, True]]),
        attached_to=np.array([[-1, -1, -1, -1, 0, -1]]),
        cargo_pos=with_pad(cargo),
        cargo_weight=np.array([[4, 9]]),
        cargo_count=np.array([[1, 0]]),
        cargo_delivered=np.array([[False, False]]),
        dest_pos=with_pad(dest),
        t=np.array([5]),
        config=SimpleNamespace(max_cycles=150, layout_radius=1.3, n_cargos=2),
    )


def _hct_px(u: float, v: float, size: int = 512) -> tuple[float, float]:
    _, vp = hct_render._layout(size, 1.7)
    return vp.to_px(u, v)


@pytest.mark.parametrize("dim", [2, 3])
def test_hct_frame_shape_and_worker_colours(dim):
    sim = _hct_standin(dim)
    frame = render_hct(sim)
    assert frame.shape == (512, 512, 3) and frame.dtype == np.uint8
    assert render_hct(sim, size=200).shape == (200, 200, 3)
    assert _pixel(frame, *_hct_px(0.0, 0.0)) == hct_render.FREE_WORKER
    assert _pixel(frame, *_hct_px(0.5, 0.9)) == hct_render.BACKGROUND  # destroyed: not drawn
    sim.alive[0, 2] = True
    assert _pixel(render_hct(sim), *_hct_px(0.5, 0.9)) == hct_render.FREE_WORKER
    shade = tuple(int(c) for c in np.rint(np.asarray(hct_render.cargo_hue(0), dtype=float) * 0.6))
    assert _pixel(frame, *_hct_px(-1.0, 0.0)) == shade  # attached worker, over its cargo


def test_hct_cargo_and_destination_share_a_hue_and_delivery_dims():
    sim = _hct_standin()
    frame = render_hct(sim)
    hue = hct_render.cargo_hue(1)
    x, y = _hct_px(0.0, -1.0)
    ring_r = hct_render.DEST_RADIUS * hct_render._layout(512, 1.7)[1].scale
    assert _pixel(frame, x + ring_r, y) == hue  # destination ring of cargo 1
    sim.cargo_count[0, 1] = 9  # full: the fill bar covers the whole square
    assert _pixel(render_hct(sim), *_hct_px(1.0, 0.0)) == hue
    sim.cargo_delivered[0, 1] = True
    delivered = render_hct(sim)
    assert _pixel(delivered, *_hct_px(1.0, 0.0)) != hue
    assert not _has(delivered, hue)


def test_hct_time_bar_colours():
    sim = _hct_standin()
    bar = hct_render._layout(512, 1.7)[0]
    assert _has(render_hct(sim)[:bar], hct_render.BAR_RUNNING)
    sim.t[0] = 150
    assert _has(render_hct(sim)[:bar], hct_render.BAR_LOST)
    sim.cargo_delivered[0] = True
    assert _has(render_hct(sim)[:bar], hct_render.BAR_WON)


def test_hct_renders_the_real_sim():
    hct_sim = pytest.importorskip("cg_envs.core.hct_sim")
    sim = hct_sim.HCTSim(n_envs=2)
    sim.reset(seed=0)
    frame = render_hct(sim, 1)
    assert frame.shape == (512, 512, 3) and frame.dtype == np.uint8
    assert _has(frame, hct_render.FREE_WORKER)


# --------------------------------------------------------------------------------------------- raster
def test_discs_clip_at_the_border_and_skip_non_finite():
    canvas = raster.new_canvas(40, 60, (0, 0, 0))
    raster.discs(canvas, [-3.0, 58.0, np.nan, 1e9, 30.0], [5.0, 39.0, 10.0, 1e9, -1e9], 10.0, (255, 0, 0))
    assert tuple(canvas[5, 0]) == (255, 0, 0) and tuple(canvas[39, 59]) == (255, 0, 0)
    assert tuple(canvas[20, 30]) == (0, 0, 0)
    raster.discs(canvas, 30.0, 20.0, 500.0, (0, 255, 0))  # larger than the stencil: the per-disc path
    assert (canvas == (0, 255, 0)).all()


def test_discs_later_wins_where_they_overlap():
    canvas = raster.new_canvas(20, 20, (0, 0, 0))
    raster.discs(canvas, [10.0, 11.0], [10.0, 10.0], 4.0, [(255, 0, 0), (0, 0, 255)])
    assert tuple(canvas[10, 10]) == (0, 0, 255)
    raster.discs(canvas, [11.0, 10.0], [10.0, 10.0], 4.0, [(0, 0, 255), (255, 0, 0)])
    assert tuple(canvas[10, 10]) == (255, 0, 0)


def test_rings_clip_and_leave_the_inside_empty():
    canvas = raster.new_canvas(50, 50, (0, 0, 0))
    raster.rings(canvas, [25.0, -5.0, np.inf], [25.0, 25.0, 0.0], [10.0, 8.0, 3.0], (9, 9, 9), thickness=2)
    assert tuple(canvas[25, 25]) == (0, 0, 0) and tuple(canvas[25, 35]) == (9, 9, 9)
    assert tuple(canvas[25, 3]) == (9, 9, 9)  # the part of the second ring inside the canvas
    raster.rings(canvas, 25.0, 25.0, 1e5, (1, 1, 1))  # enormous: no error
    raster.rings(canvas, [], [], 3.0, (1, 1, 1))


def test_lines_leaving_the_canvas_are_clipped():
    canvas = raster.new_canvas(50, 50, (0, 0, 0))
    raster.lines(canvas, -1e6, -1e6, 1e6, 1e6, (7, 7, 7))  # a diagonal far beyond both corners
    assert all(tuple(canvas[k, k]) == (7, 7, 7) for k in range(50))
    raster.lines(canvas, [-10.0, 60.0, np.nan, 5.0], [25.0, 60.0, 1.0, 5.0], [100.0, 80.0, 3.0, 5.0],
                 [25.0, 90.0, 3.0, 5.0], [(1, 2, 3), (4, 5, 6), (7, 8, 9), (3, 3, 3)], thickness=3)
    assert tuple(canvas[25, 0]) == (1, 2, 3) and tuple(canvas[26, 49]) == (1, 2, 3)
    assert tuple(canvas[5, 5]) == (3, 3, 3)  # a zero-length segment is one brush stamp


def test_rectangles_and_text_clip():
    canvas = raster.new_canvas(20, 20, (0, 0, 0))
    raster.fill_rect(canvas, -5, -5, 2, 2, (5, 5, 5))
    raster.fill_rect(canvas, 30, 30, 40, 40, (6, 6, 6))
    raster.rect_outline(canvas, 10, 10, 100, 100, (8, 8, 8), thickness=2)
    assert tuple(canvas[0, 0]) == (5, 5, 5) and tuple(canvas[11, 15]) == (8, 8, 8)
    assert tuple(canvas[15, 15]) == (0, 0, 0)
    raster.text(canvas, 15, -2, "T 12/140 ?", (4, 4, 4), scale=2)
    raster.text(canvas, -100, 5, "X", (4, 4, 4))
    assert _has(canvas, (4, 4, 4))
    assert raster.text_size("AB", 2) == (14, 10)


def test_time_bar_fill_fraction():
    canvas = raster.new_canvas(10, 100, (0, 0, 0))
    raster.time_bar(canvas, 0.25, 3, (1, 1, 1), (2, 2, 2))
    assert tuple(canvas[0, 24]) == (1, 1, 1) and tuple(canvas[2, 25]) == (2, 2, 2)
    assert tuple(canvas[3, 0]) == (0, 0, 0)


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


def test_importing_render_pulls_neither_matplotlib_nor_torch():
    code = "import sys, cg_envs.render; assert not {'matplotlib', 'torch'} & set(sys.modules)"
    subprocess.run([sys.executable, "-c", code], check=True)
