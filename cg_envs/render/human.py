"""Human-mode display: show ``rgb_array`` frames in a matplotlib window without blocking.

matplotlib is imported only inside these functions, so importing ``cg_envs`` never pulls it in. Under a
non-interactive backend (Agg, PDF, SVG, ...: a headless machine, a test run) ``show_frame`` does nothing and
returns ``None``, so an env made with ``render_mode="human"`` still runs there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

_NON_INTERACTIVE = frozenset({"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"})


@dataclass
class Window:
    """A matplotlib figure showing one image; returned by ``show_frame`` and passed back to it."""

    figure: Any
    """The ``matplotlib.figure.Figure``."""
    image: Any
    """The ``AxesImage`` whose data each frame replaces."""


def _pyplot():
    """Import ``matplotlib.pyplot`` with an install hint if matplotlib is missing."""
    try:
        import matplotlib.pyplot as plt
    except ImportError as err:
        raise ImportError("render_mode='human' needs matplotlib: pip install matplotlib") from err
    return plt


def _interactive_backend(plt) -> bool:
    """Whether the active backend can show a window (not Agg, PDF, SVG, ...)."""
    backend = str(plt.get_backend()).lower()
    return backend.removeprefix("module://") not in _NON_INTERACTIVE


def show_frame(frame: np.ndarray, window: Window | None = None, *, title: str = "cg-marl",
               pause: float = 0.001) -> Window | None:
    """Show ``frame`` in a window, reusing ``window`` if it is still open, and return without blocking.

    Args:
        frame: ``(H, W, 3)`` uint8 image.
        window: the value this function returned last time, or ``None`` to open a new window.
        title: window title.
        pause: seconds given to the GUI event loop (``plt.pause``) so the window repaints.

    Returns:
        The window to pass to the next call, or ``None`` under a non-interactive backend (nothing shown).

    Raises:
        ImportError: matplotlib is not installed (the message says ``pip install matplotlib``).
    """
    plt = _pyplot()
    if not _interactive_backend(plt):
        return None
    if window is None or not plt.fignum_exists(window.figure.number):
        h, w = frame.shape[:2]
        figure = plt.figure(title, figsize=(w / 100, h / 100), dpi=100)
        figure.clf()
        axes = figure.add_axes((0.0, 0.0, 1.0, 1.0))
        axes.set_axis_off()
        window = Window(figure=figure, image=axes.imshow(frame, interpolation="nearest"))
        plt.show(block=False)
    elif window.image.get_array().shape != frame.shape:
        window.image.set_data(frame)
        window.image.set_extent((-0.5, frame.shape[1] - 0.5, frame.shape[0] - 0.5, -0.5))
    else:
        window.image.set_data(frame)
    plt.pause(pause)
    return window


def close_window(window: Window | None) -> None:
    """Close a window returned by ``show_frame`` (``None`` is accepted and ignored)."""
    if window is None:
        return
    plt = _pyplot()
    plt.close(window.figure)
