"""Drawing on a Pillow image: the world-to-pixel viewport, cached text, framed panels, time bar, legends.

Coordinates are pixels as floats: ``x`` is the column, ``y`` the row (row 0 at the top), pixel ``(r, c)``
centred on ``(x=c, y=r)``, as in Pillow. Pillow clips every shape at the image border. Pillow is imported
inside the functions that draw, so importing ``cg_envs`` (or this module) does not import it.

Text uses the font bundled with Pillow (``ImageFont.load_default(size)``, Pillow >= 10.1). A label is
rasterised once per (string, size) and kept as a mask, because drawing a string through FreeType costs
about ten times more than stamping its mask, and most labels (``I0``, ``C1 3/4``) repeat every frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, overload

import numpy as np

from cg_envs.render import palette
from cg_envs.render.palette import Color


def pillow():
    """``(Image, ImageDraw, ImageFont)`` from Pillow, with an install hint if it is missing."""
    try:
        from PIL import Image, ImageDraw, ImageFont
    except ImportError as err:
        hint = 'pip install pillow, or the render extra: pip install "cg-marl[render]"'
        raise ImportError(f"rendering needs Pillow: {hint}") from err
    return Image, ImageDraw, ImageFont


def new_image(width: int, height: int, color: Color = palette.BACKGROUND):
    """A ``width x height`` RGB ``PIL.Image`` filled with ``color``."""
    Image, _, _ = pillow()
    return Image.new("RGB", (int(width), int(height)), rgb(color))


def to_array(image) -> np.ndarray:
    """The pixels of an RGB image as a new, writable array of shape ``(H, W, 3)`` uint8."""
    return np.array(image, dtype=np.uint8)


def text_px(size: int) -> int:
    """Font size (pixels) for a frame of height ``size``: 13 at 512, never under 8."""
    return max(8, round(13 * size / 512))


# --------------------------------------------------------------------------------------------- text
@lru_cache(maxsize=16)
def font(px: int):
    """The font bundled with Pillow at ``px`` pixels."""
    _, _, ImageFont = pillow()
    return ImageFont.load_default(size=px)


@lru_cache(maxsize=4096)
def _text_mask(s: str, px: int):
    """``s`` rasterised as an ``L`` mask cropped to its ink box."""
    Image, ImageDraw, _ = pillow()
    left, top, right, bottom = font(px).getbbox(s)
    mask = Image.new("L", (max(right - left, 1), max(bottom - top, 1)), 0)
    ImageDraw.Draw(mask).text((-left, -top), s, fill=255, font=font(px))
    return mask


def text_size(s: str, px: int) -> tuple[int, int]:
    """Width and height in pixels of the ink of ``s`` drawn by :func:`text`."""
    return _text_mask(s, px).size if s else (0, 0)


def text(draw, x: float, y: float, s: str, color: Color, px: int, anchor: str = "lt",
         backdrop: Color | None = None) -> None:
    """Draw ``s`` with its ink box placed by ``anchor`` at pixel ``(x, y)``.

    ``anchor`` is two letters: horizontal ``l`` / ``m`` / ``r`` (left, middle, right of the ink at ``x``)
    and vertical ``t`` / ``m`` / ``b`` (top, middle, bottom at ``y``). ``backdrop`` fills the ink box (plus
    one pixel) first, so that the text stays readable over lines. Non-finite positions draw nothing.
    """
    if not s or not _finite(x, y):
        return
    mask = _text_mask(s, px)
    w, h = mask.size
    x0 = int(round(x - {"l": 0.0, "m": w / 2, "r": w}[anchor[0]]))
    y0 = int(round(y - {"t": 0.0, "m": h / 2, "b": h}[anchor[1]]))
    if backdrop is not None:
        draw.rectangle((x0 - 1, y0 - 1, x0 + w, y0 + h), fill=rgb(backdrop))
    draw.bitmap((x0, y0), mask, fill=rgb(color))


# --------------------------------------------------------------------------------------------- shapes
def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


@overload
def rgb(color: None) -> None: ...


@overload
def rgb(color: Sequence[Any] | np.ndarray) -> Color: ...


def rgb(color: Sequence[Any] | np.ndarray | None) -> Color | None:
    """A colour as the tuple of Python ints Pillow takes (``None`` stays ``None``)."""
    return None if color is None else (int(color[0]), int(color[1]), int(color[2]))


def disc(draw, x: float, y: float, r: float, fill: Color, outline: Color | None = None, width: int = 1) -> None:
    """A filled disc of radius ``r`` centred on ``(x, y)``, with an optional outline ``width`` pixels wide."""
    if _finite(x, y, r) and r > 0:
        draw.ellipse((x - r, y - r, x + r, y + r), fill=rgb(fill), outline=rgb(outline), width=width)


def ring(draw, x: float, y: float, r: float, color: Color, width: int = 1) -> None:
    """A circle of radius ``r`` centred on ``(x, y)``, ``width`` pixels wide (drawn inside the radius)."""
    if _finite(x, y, r) and r > 0:
        draw.ellipse((x - r, y - r, x + r, y + r), outline=rgb(color), width=width)


def cross(draw, x: float, y: float, d: float, color: Color, width: int = 1) -> None:
    """An ``x`` of half-size ``d`` centred on ``(x, y)``."""
    if _finite(x, y, d):
        draw.line((x - d, y - d, x + d, y + d), fill=rgb(color), width=width)
        draw.line((x - d, y + d, x + d, y - d), fill=rgb(color), width=width)


def diamond(draw, x: float, y: float, d: float, fill: Color, outline: Color | None = None) -> None:
    """A filled diamond (a square on its corner) of half-diagonal ``d`` centred on ``(x, y)``."""
    if _finite(x, y, d):
        draw.polygon([(x, y - d), (x + d, y), (x, y + d), (x - d, y)], fill=rgb(fill), outline=rgb(outline))


# --------------------------------------------------------------------------------------------- viewport
@dataclass(frozen=True)
class Viewport:
    """Maps a square world window ``[lo, hi]^2`` onto a pixel box of the image (world ``v`` points up)."""

    left: int
    """Column of the box's left edge."""
    top: int
    """Row of the box's top edge."""
    width: int
    """Box width in pixels."""
    height: int
    """Box height in pixels."""
    lo: float
    """World coordinate at the left / bottom edge."""
    hi: float
    """World coordinate at the right / top edge."""

    @property
    def right(self) -> int:
        """Column of the box's right edge (inclusive)."""
        return self.left + self.width - 1

    @property
    def bottom(self) -> int:
        """Row of the box's bottom edge (inclusive)."""
        return self.top + self.height - 1

    @property
    def scale(self) -> float:
        """Pixels per world unit (the smaller of the two axes, for sizes drawn as circles)."""
        return min(self.width, self.height) / (self.hi - self.lo)

    def to_px(self, u, v) -> tuple[np.ndarray, np.ndarray]:
        """World ``(u, v)`` to pixel ``(x, y)`` floats; ``u`` grows to the right, ``v`` upward."""
        span = self.hi - self.lo
        x = self.left - 0.5 + (np.asarray(u, dtype=np.float64) - self.lo) * (self.width / span)
        y = self.top - 0.5 + (self.hi - np.asarray(v, dtype=np.float64)) * (self.height / span)
        return x, y


def axis_frame(draw, vp: Viewport, tick: float = 1.0) -> None:
    """Frame a viewport: faint axes through the world origin, a border, and a tick every ``tick`` world units."""
    ox, oy = vp.to_px(0.0, 0.0)
    draw.line((vp.left, float(oy), vp.right, float(oy)), fill=palette.AXES)
    draw.line((float(ox), vp.top, float(ox), vp.bottom), fill=palette.AXES)
    draw.rectangle((vp.left, vp.top, vp.right, vp.bottom), outline=palette.FRAME)
    length = max(3, min(vp.width, vp.height) // 80)
    k = np.arange(np.ceil(vp.lo / tick), np.floor(vp.hi / tick) + 1) * tick
    tx, ty = vp.to_px(k, k)
    for x, y in zip(tx.tolist(), ty.tolist(), strict=True):  # a dozen ticks, drawn once per background
        draw.line((x, vp.top, x, vp.top + length), fill=palette.FRAME)
        draw.line((x, vp.bottom, x, vp.bottom - length), fill=palette.FRAME)
        draw.line((vp.left, y, vp.left + length, y), fill=palette.FRAME)
        draw.line((vp.right, y, vp.right - length, y), fill=palette.FRAME)


def time_bar(draw, width: int, frac: float, height: int, fill: Color) -> None:
    """A progress bar across the top ``height`` rows of an image ``width`` wide, filled to ``frac`` (0..1)."""
    frac = float(np.clip(frac, 0.0, 1.0)) if np.isfinite(frac) else 0.0
    draw.rectangle((0, 0, width - 1, height - 1), fill=palette.AXES)
    filled = int(round(frac * width))
    if filled > 0:
        draw.rectangle((0, 0, filled - 1, height - 1), fill=rgb(fill))


# --------------------------------------------------------------------------------------------- legend
@dataclass(frozen=True)
class Key:
    """One legend row: a swatch and its text."""

    text: str
    """What the swatch means."""
    shape: str
    """``disc``, ``ring``, ``square``, ``diamond``, ``line`` or ``cross``."""
    colors: tuple[Color, ...]
    """One colour, or several swatches side by side (e.g. the first cluster colours)."""
    outline: Color | None = None
    """Outline of a disc / square / diamond swatch."""
    width: int = 1
    """Line width of a ring / line / cross / outline swatch."""


def _swatch(draw, key: Key, x: float, y: float, r: float) -> None:
    """Draw one swatch of ``key`` centred on ``(x, y)`` with half-size ``r``."""
    for i, color in enumerate(key.colors):  # a few swatches side by side
        cx = x + i * 2.2 * r
        if key.shape == "disc":
            disc(draw, cx, y, r, color, key.outline, key.width)
        elif key.shape == "ring":
            ring(draw, cx, y, r, color, key.width)
        elif key.shape == "square":
            draw.rectangle((cx - r, y - r, cx + r, y + r), fill=rgb(color), outline=rgb(key.outline),
                           width=key.width)
        elif key.shape == "diamond":
            diamond(draw, cx, y, r, color, key.outline)
        elif key.shape == "line":
            draw.line((cx - r, y, cx + r, y), fill=rgb(color), width=key.width)
        elif key.shape == "cross":
            cross(draw, cx, y, 0.8 * r, color, key.width)
        else:
            raise ValueError(f"unknown swatch shape {key.shape!r}")


def _legend_layout(keys: list[Key], px: int, max_width: int | None) -> tuple[list[tuple[int, int]], int, int]:
    """Where each key's swatch starts (offsets from the box's top-left corner) and the box's size.

    Without ``max_width`` the keys are stacked one per row, texts aligned; with it they flow left to right
    and wrap to a new row before the box would be wider than ``max_width``.
    """
    row, pad, r = round(1.45 * px), round(0.5 * px), 0.45 * px
    swatch_w = [round((2.2 * len(k.colors) + 0.4) * r) for k in keys]
    text_w = [text_size(k.text, px)[0] for k in keys]
    if max_width is None:
        width = max(swatch_w) + max(text_w)
        return [(pad, pad + row * i) for i in range(len(keys))], 2 * pad + width, 2 * pad + row * len(keys)
    places, x, y, width, gap = [], 0, 0, 0, round(1.2 * px)
    for sw, tw in zip(swatch_w, text_w, strict=True):  # a handful of keys
        if x > 0 and x + sw + tw > max_width - 2 * pad:
            x, y = 0, y + row
        places.append((pad + x, pad + y))
        width = max(width, x + sw + tw)
        x += sw + tw + gap
    return places, 2 * pad + width, 2 * pad + y + row


def legend_size(keys: list[Key], px: int, max_width: int | None = None) -> tuple[int, int]:
    """Width and height in pixels of the box :func:`legend` draws."""
    _, w, h = _legend_layout(keys, px, max_width)
    return w, h


def legend(draw, x: float, y: float, keys: list[Key], px: int, anchor: str = "lt",
           max_width: int | None = None) -> tuple[int, int, int, int]:
    """Draw a framed legend box, its corner placed by ``anchor`` (as in :func:`text`) at ``(x, y)``.

    Keys are stacked one per row, or, with ``max_width``, flow in rows no wider than that.

    Returns:
        The box ``(left, top, right, bottom)`` in pixels.
    """
    places, w, h = _legend_layout(keys, px, max_width)
    left = int(round(x - {"l": 0.0, "m": w / 2, "r": w}[anchor[0]]))
    top = int(round(y - {"t": 0.0, "m": h / 2, "b": h}[anchor[1]]))
    draw.rectangle((left, top, left + w - 1, top + h - 1), fill=palette.LEGEND_FILL, outline=palette.INK)
    row, r = round(1.45 * px), 0.45 * px
    stacked_text_x = max(round((2.2 * len(k.colors) + 0.4) * r) for k in keys)
    for key, (dx, dy) in zip(keys, places, strict=True):  # a handful of keys
        cy = top + dy + row / 2
        _swatch(draw, key, left + dx + r, cy, r)
        tx = stacked_text_x if max_width is None else round((2.2 * len(key.colors) + 0.4) * r)
        text(draw, left + dx + tx, cy, key.text, palette.INK, px, anchor="lm")
    return left, top, left + w - 1, top + h - 1


def draw_on(image) -> Any:
    """An ``ImageDraw.Draw`` for ``image``."""
    _, ImageDraw, _ = pillow()
    return ImageDraw.Draw(image)
