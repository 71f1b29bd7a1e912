"""The one palette of every picture: the scene frames, the Cooperation Graph panel and the dashboard.

Colours are RGB tuples of Matplotlib's qualitative ``tab10`` / ``tab20`` colormaps (values copied here, so
that the envs need no matplotlib), split into two families that never share a colour:

* targets (what agents act on) take red, green and grey, by type: invader and cargo red, landmark and
  destination green, gathering point grey. Instances of a type are told apart by a label (``I0``, ``L2``,
  ``C1``, ``D1``, ``G0``), the same in the scene, the graph panel and the dashboard.
* agents take the other seven ``tab10`` colours: by cluster when the CG render passes them (cluster ``k``
  is ``CLUSTERS[k]``: blue, orange, purple, cyan, pink, olive, brown, then the light ``tab20`` partners of
  those, then again from the start); the env renderer alone draws every agent ``AGENT`` (blue) and an agent
  busy with a target (a hunter holding an invader, a worker attached to a cargo) ``AGENT_BUSY`` (cyan).

Neutrals (background, ink, axes) and the time-bar colours are here too, so that no module picks its own.
"""

from __future__ import annotations

import numpy as np

Color = tuple[int, int, int]

# tab10, in matplotlib's order
BLUE, ORANGE, GREEN, RED, PURPLE = (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189)
BROWN, PINK, GREY, OLIVE, CYAN = (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)
LIGHT = {BLUE: (174, 199, 232), ORANGE: (255, 187, 120), GREEN: (152, 223, 138), RED: (255, 152, 150),
         PURPLE: (197, 176, 213), BROWN: (196, 156, 148), PINK: (247, 182, 210), GREY: (199, 199, 199),
         OLIVE: (219, 219, 141), CYAN: (158, 218, 229)}
"""The light partner of each tab10 colour in tab20."""

# neutrals
BACKGROUND: Color = (250, 250, 250)
INK: Color = (60, 60, 60)
"""Text and legend borders."""
FRAME: Color = (90, 90, 90)
"""Panel borders and ticks."""
AXES: Color = (225, 225, 225)
"""Axes through the world origin, and the time bar's track."""
LEGEND_FILL: Color = (255, 255, 255)
BLACK: Color = (0, 0, 0)

# agents
CLUSTERS: tuple[Color, ...] = (BLUE, ORANGE, PURPLE, CYAN, PINK, OLIVE, BROWN)
CLUSTERS = CLUSTERS + tuple(LIGHT[c] for c in CLUSTERS)
"""Cluster ``k`` is ``CLUSTERS[k % 14]``: the seven tab10 colours no target uses, then their tab20 partners."""
AGENT: Color = BLUE
"""Every agent, when the renderer is given no per-agent colours."""
AGENT_BUSY: Color = CYAN
"""An agent holding an invader / attached to a cargo, when the renderer is given no per-agent colours."""

# targets
TARGET_TYPES: dict[str, tuple[Color, str, str]] = {
    "invader": (RED, "I", "invader"),
    "landmark": (GREEN, "L", "landmark"),
    "cargo": (RED, "C", "cargo"),
    "dest": (GREEN, "D", "destination"),
    "gather": (GREY, "G", "gathering point"),
}
"""Target type (the prefix of a target name such as ``invader_2``) -> (colour, label letter, legend name)."""

# episode state (the time bar)
RUNNING: Color = (110, 110, 110)
WON: Color = GREEN
LOST: Color = RED


def blend(color: Color, toward: Color, amount: float) -> Color:
    """Mix ``amount`` (0..1) of ``toward`` into ``color``, e.g. to fade a colour toward the background."""
    r, g, b = (int(round(c + (t - c) * amount)) for c, t in zip(color, toward, strict=True))
    return r, g, b


def cluster_colors(n: int) -> np.ndarray:
    """The colours of clusters ``0 .. n-1``, shape ``(n, 3)`` uint8."""
    return np.asarray(CLUSTERS, dtype=np.uint8)[np.arange(n) % len(CLUSTERS)]


def _split(name: str) -> tuple[str, str]:
    """``"invader_2"`` -> ``("invader", "2")``, refusing an unknown type."""
    kind, _, index = name.rpartition("_")
    if kind not in TARGET_TYPES:
        raise ValueError(f"unknown target type in {name!r}; known: {sorted(TARGET_TYPES)}")
    return kind, index


def target_type(name: str) -> str:
    """The type of a target name: ``"landmark_3"`` -> ``"landmark"``."""
    return _split(name)[0]


def target_label(name: str) -> str:
    """The short label drawn for a target: ``"invader_0"`` -> ``"I0"``, ``"dest_1"`` -> ``"D1"``."""
    kind, index = _split(name)
    return TARGET_TYPES[kind][1] + index


def target_color(name: str) -> Color:
    """The colour of a target name, by its type."""
    return TARGET_TYPES[_split(name)[0]][0]


def target_colors(names: list[str]) -> np.ndarray:
    """The colours of targets by type, shape ``(T, 3)`` uint8."""
    return np.asarray([target_color(n) for n in names], dtype=np.uint8).reshape(len(names), 3)


def mpl(color) -> tuple[float, float, float]:
    """An RGB colour (0..255) as the 0..1 floats matplotlib takes."""
    r, g, b = (float(c) / 255.0 for c in color)
    return r, g, b
