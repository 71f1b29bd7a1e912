"""Tiny vectorised drawing primitives on an ``(H, W, 3) uint8`` canvas (numpy only).

Coordinates are pixels as floats: ``x`` is the column, ``y`` the row (row 0 at the top), and pixel ``(r, c)``
has its centre at ``(x=c, y=r)``. Every primitive clips at the canvas border: shapes partly or wholly outside,
and non-finite coordinates, are drawn as far as they are visible and never raise. Each primitive draws many
shapes in one call (arrays of centres / end points, one colour or one colour per shape); within a call,
where shapes overlap the later one wins (painter's order), so callers sort by depth before drawing.

How each is vectorised:

* discs: one pixel stencil of the largest radius, broadcast over all centres (a local bounding box each);
  only discs larger than ``_STENCIL_MAX`` pixels fall back to a loop with one clipped box each.
* rings: points sampled densely along each circle (and across its thickness), so the cost follows the
  perimeter, not the area; a circle hundreds of pixels wide costs a few thousand points.
* lines: segments clipped to the canvas (Liang-Barsky), then sampled at one point per pixel of the longest.
* rectangles and text: slices (a handful per frame).

No colours are chosen here; the legends live in ``aii_render`` and ``hct_render``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

Color = tuple[int, int, int]

_STENCIL_MAX = 48
"""Discs up to this radius (pixels) share one broadcast stencil; larger ones are drawn one box at a time."""


# --------------------------------------------------------------------------------------------- helpers
def new_canvas(height: int, width: int, color: Color) -> np.ndarray:
    """A canvas filled with one colour.

    Returns:
        Shape ``(height, width, 3)`` uint8.
    """
    out = np.empty((height, width, 3), dtype=np.uint8)
    out[...] = color
    return out


def blend(color: Color, toward: Color, amount: float) -> Color:
    """Mix ``amount`` (0..1) of ``toward`` into ``color``, e.g. to dim a colour toward the background."""
    return tuple(int(round(c + (t - c) * amount)) for c, t in zip(color, toward, strict=True))


def _colors(color, n: int) -> np.ndarray:
    """One colour ``(3,)`` or one per shape ``(n, 3)`` as an ``(n or 1, 3)`` uint8 array."""
    arr = np.asarray(color, dtype=np.uint8)
    if arr.ndim == 1:
        return arr[None, :]
    if arr.shape != (n, 3):
        raise ValueError(f"color must have shape (3,) or ({n}, 3), got {arr.shape}")
    return arr


def _paint(canvas: np.ndarray, owner: np.ndarray, rows: np.ndarray, cols: np.ndarray,
           colors: np.ndarray) -> None:
    """Write ``colors[owner]`` at ``(rows, cols)``; where a pixel is listed twice the last entry wins.

    Numpy does not promise which of repeated fancy-index writes lands, so when the colours can differ the
    last write per pixel is found explicitly (a unique over the reversed pixel ids).
    """
    if rows.size == 0:
        return
    if colors.shape[0] == 1:
        canvas[rows, cols] = colors[0]
        return
    lin = rows * canvas.shape[1] + cols
    _, first_rev = np.unique(lin[::-1], return_index=True)
    keep = lin.size - 1 - first_rev
    canvas[rows[keep], cols[keep]] = colors[owner[keep]]


def _as_1d(*arrays) -> list[np.ndarray]:
    """Broadcast scalars / arrays to equal-length float64 1-D arrays."""
    return [a.astype(np.float64).ravel() for a in np.broadcast_arrays(*(np.atleast_1d(a) for a in arrays))]


# --------------------------------------------------------------------------------------------- viewport
@dataclass(frozen=True)
class Viewport:
    """Maps a square world window ``[lo, hi]^2`` onto a pixel box of the canvas (world ``v`` points up)."""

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
    def scale(self) -> float:
        """Pixels per world unit (the smaller of the two axes, for sizes drawn as circles)."""
        return min(self.width, self.height) / (self.hi - self.lo)

    def to_px(self, u, v) -> tuple[np.ndarray, np.ndarray]:
        """World ``(u, v)`` to pixel ``(x, y)`` floats; ``u`` grows to the right, ``v`` upward."""
        span = self.hi - self.lo
        x = self.left - 0.5 + (np.asarray(u, dtype=np.float64) - self.lo) * (self.width / span)
        y = self.top - 0.5 + (self.hi - np.asarray(v, dtype=np.float64)) * (self.height / span)
        return x, y


# --------------------------------------------------------------------------------------------- discs
def _disc_pixels(cx, cy, r, h: int, w: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixels covered by each disc, as ``(owner, rows, cols)`` with owners ascending."""
    ok = np.isfinite(cx) & np.isfinite(cy) & np.isfinite(r) & (r > 0)
    ok &= (cx + r >= -0.5) & (cx - r <= w - 0.5) & (cy + r >= -0.5) & (cy - r <= h - 0.5)
    idx = np.flatnonzero(ok)
    empty = np.zeros(0, dtype=np.intp)
    if idx.size == 0:
        return empty, empty, empty
    cx, cy, r = cx[idx], cy[idx], r[idx]
    big = int(np.ceil(r.max()))
    if big <= _STENCIL_MAX:
        d = np.arange(-big, big + 1)
        dy, dx = np.repeat(d, d.size), np.tile(d, d.size)
        ry = np.rint(cy)[:, None].astype(np.intp) + dy  # (n, k) rows of each disc's local box
        rx = np.rint(cx)[:, None].astype(np.intp) + dx
        inside = (rx - cx[:, None]) ** 2 + (ry - cy[:, None]) ** 2 <= (r * r)[:, None]
        inside &= (rx >= 0) & (rx < w) & (ry >= 0) & (ry < h)
        k = np.nonzero(inside)[0]
        return idx[k], ry[inside], rx[inside]
    owners, rows, cols = [], [], []
    for j in range(idx.size):  # only for discs larger than the stencil: rare and few
        r0, r1 = max(int(np.floor(cy[j] - r[j])), 0), min(int(np.ceil(cy[j] + r[j])), h - 1)
        c0, c1 = max(int(np.floor(cx[j] - r[j])), 0), min(int(np.ceil(cx[j] + r[j])), w - 1)
        yy, xx = np.mgrid[r0 : r1 + 1, c0 : c1 + 1]
        inside = (xx - cx[j]) ** 2 + (yy - cy[j]) ** 2 <= r[j] ** 2
        rows.append(yy[inside])
        cols.append(xx[inside])
        owners.append(np.full(rows[-1].size, idx[j], dtype=np.intp))
    return np.concatenate(owners), np.concatenate(rows), np.concatenate(cols)


def discs(canvas: np.ndarray, cx, cy, radius, color) -> None:
    """Draw filled discs.

    Args:
        canvas: ``(H, W, 3)`` uint8, drawn on in place.
        cx, cy: centres in pixels, scalars or shape ``(n,)``.
        radius: radius in pixels, scalar or ``(n,)``.
        color: one ``(3,)`` colour or one per disc ``(n, 3)``.
    """
    cx, cy, radius = _as_1d(cx, cy, radius)
    colors = _colors(color, cx.size)
    owner, rows, cols = _disc_pixels(cx, cy, radius, canvas.shape[0], canvas.shape[1])
    _paint(canvas, owner, rows, cols, colors)


# --------------------------------------------------------------------------------------------- rings
def rings(canvas: np.ndarray, cx, cy, radius, color, thickness: float = 1.0) -> None:
    """Draw circle outlines (rings) of a given thickness, centred on the radius.

    Arcs of circles many times larger than the canvas may show gaps (the angular sampling is capped).

    Args:
        canvas: ``(H, W, 3)`` uint8, drawn on in place.
        cx, cy: centres in pixels, scalars or shape ``(n,)``.
        radius: radius in pixels, scalar or ``(n,)``.
        color: one ``(3,)`` colour or one per ring ``(n, 3)``.
        thickness: line width in pixels (>= 1).
    """
    cx, cy, radius = _as_1d(cx, cy, radius)
    colors = _colors(color, cx.size)
    h, w = canvas.shape[:2]
    half = max(thickness, 1.0) / 2.0
    outer = radius + half
    ok = np.isfinite(cx) & np.isfinite(cy) & np.isfinite(radius) & (radius > 0)
    ok &= (cx + outer >= -0.5) & (cx - outer <= w - 0.5) & (cy + outer >= -0.5) & (cy - outer <= h - 0.5)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return
    band = np.arange(-half + 0.5, half - 0.5 + 1e-9, 0.5)  # radial offsets half a pixel apart: no holes
    rr = np.maximum(radius[idx][:, None] + band, 0.0)  # (n, nb)
    n_ang = int(min(np.ceil(2.0 * np.pi * rr.max() * 1.5) + 8, 16 * (h + w)))
    ang = np.linspace(0.0, 2.0 * np.pi, n_ang, endpoint=False)
    x = np.rint(cx[idx][:, None, None] + rr[..., None] * np.cos(ang))  # (n, nb, n_ang)
    y = np.rint(cy[idx][:, None, None] + rr[..., None] * np.sin(ang))
    inside = (x >= 0) & (x < w) & (y >= 0) & (y < h)
    owner = idx[np.nonzero(inside)[0]]
    _paint(canvas, owner, y[inside].astype(np.intp), x[inside].astype(np.intp), colors)


# --------------------------------------------------------------------------------------------- lines
def _clip_segments(x0, y0, x1, y1, xmin: float, xmax: float, ymin: float, ymax: float):
    """Liang-Barsky clipping of many segments to a rectangle.

    Returns:
        ``(keep, t0, t1)``: which segments are (partly) inside, and the parameter range of the visible part.
    """
    dx, dy = x1 - x0, y1 - y0
    t0, t1 = np.zeros_like(x0), np.ones_like(x0)
    keep = np.isfinite(x0) & np.isfinite(y0) & np.isfinite(x1) & np.isfinite(y1)
    with np.errstate(divide="ignore", invalid="ignore"):
        for p, q in ((-dx, x0 - xmin), (dx, xmax - x0), (-dy, y0 - ymin), (dy, ymax - y0)):
            keep &= ~((p == 0) & (q < 0))  # parallel to this edge and outside it
            ratio = q / p
            t0 = np.where(p < 0, np.maximum(t0, ratio), t0)
            t1 = np.where(p > 0, np.minimum(t1, ratio), t1)
    keep &= t0 <= t1
    return keep, t0, t1


def lines(canvas: np.ndarray, x0, y0, x1, y1, color, thickness: int = 1) -> None:
    """Draw straight segments from ``(x0, y0)`` to ``(x1, y1)``.

    Args:
        canvas: ``(H, W, 3)`` uint8, drawn on in place.
        x0, y0, x1, y1: end points in pixels, scalars or shape ``(n,)``.
        color: one ``(3,)`` colour or one per segment ``(n, 3)``.
        thickness: width in pixels (a square brush of this side).
    """
    x0, y0, x1, y1 = _as_1d(x0, y0, x1, y1)
    colors = _colors(color, x0.size)
    h, w = canvas.shape[:2]
    thickness = max(int(thickness), 1)
    pad = thickness / 2.0
    keep, t0, t1 = _clip_segments(x0, y0, x1, y1, -0.5 - pad, w - 0.5 + pad, -0.5 - pad, h - 0.5 + pad)
    idx = np.flatnonzero(keep)
    if idx.size == 0:
        return
    dx, dy = x1[idx] - x0[idx], y1[idx] - y0[idx]
    ax, ay = x0[idx] + t0[idx] * dx, y0[idx] + t0[idx] * dy
    span = t1[idx] - t0[idx]
    n = int(np.ceil((np.maximum(np.abs(dx), np.abs(dy)) * span).max())) + 1
    s = np.linspace(0.0, 1.0, n)
    x = ax[:, None] + (span * dx)[:, None] * s  # (m, n), at most one step of a pixel along the long axis
    y = ay[:, None] + (span * dy)[:, None] * s
    if thickness > 1:
        o = np.arange(thickness) - (thickness - 1) / 2.0
        ox, oy = np.tile(o, thickness), np.repeat(o, thickness)
        x = (x[..., None] + ox).reshape(idx.size, -1)
        y = (y[..., None] + oy).reshape(idx.size, -1)
    x, y = np.rint(x), np.rint(y)
    inside = (x >= 0) & (x < w) & (y >= 0) & (y < h)
    owner = idx[np.nonzero(inside)[0]]
    _paint(canvas, owner, y[inside].astype(np.intp), x[inside].astype(np.intp), colors)


# --------------------------------------------------------------------------------------------- rectangles
def fill_rect(canvas: np.ndarray, left: float, top: float, right: float, bottom: float, color: Color) -> None:
    """Fill the pixels whose centres lie in ``[left, right] x [top, bottom]`` (clipped to the canvas)."""
    h, w = canvas.shape[:2]
    if not all(np.isfinite(v) for v in (left, top, right, bottom)):
        return
    c0, c1 = max(int(np.ceil(left)), 0), min(int(np.floor(right)), w - 1)
    r0, r1 = max(int(np.ceil(top)), 0), min(int(np.floor(bottom)), h - 1)
    if c0 <= c1 and r0 <= r1:
        canvas[r0 : r1 + 1, c0 : c1 + 1] = color


def rect_outline(canvas: np.ndarray, left: float, top: float, right: float, bottom: float, color: Color,
                 thickness: int = 1) -> None:
    """Outline ``[left, right] x [top, bottom]`` with a border ``thickness`` pixels wide, drawn inside it."""
    t = max(int(thickness), 1) - 1
    fill_rect(canvas, left, top, right, top + t, color)
    fill_rect(canvas, left, bottom - t, right, bottom, color)
    fill_rect(canvas, left, top, left + t, bottom, color)
    fill_rect(canvas, right - t, top, right, bottom, color)


def axis_frame(canvas: np.ndarray, vp: Viewport, color: Color, grid_color: Color, tick: float = 1.0) -> None:
    """Frame a viewport: faint axes through the world origin, a border, and a tick every ``tick`` world units.

    Args:
        canvas: ``(H, W, 3)`` uint8, drawn on in place.
        vp: the viewport to frame.
        color: border and tick colour.
        grid_color: colour of the two axes through the origin.
        tick: spacing of the ticks along the border, in world units.
    """
    right, bottom = vp.left + vp.width - 1, vp.top + vp.height - 1
    ox, oy = vp.to_px(0.0, 0.0)
    lines(canvas, [vp.left, ox], [oy, vp.top], [right, ox], [oy, bottom], grid_color)
    rect_outline(canvas, vp.left, vp.top, right, bottom, color)
    k = np.arange(np.ceil(vp.lo / tick), np.floor(vp.hi / tick) + 1) * tick
    tx, ty = vp.to_px(k, k)
    length = max(3, min(vp.width, vp.height) // 80)
    n = k.size
    lines(canvas,
          np.concatenate([tx, tx, np.full(n, vp.left), np.full(n, right)]),
          np.concatenate([np.full(n, vp.top), np.full(n, bottom), ty, ty]),
          np.concatenate([tx, tx, np.full(n, vp.left + length), np.full(n, right - length)]),
          np.concatenate([np.full(n, vp.top + length), np.full(n, bottom - length), ty, ty]),
          color)


def time_bar(canvas: np.ndarray, frac: float, height: int, fill: Color, track: Color) -> None:
    """A progress bar across the full width of the top ``height`` rows, filled to ``frac`` (0..1)."""
    w = canvas.shape[1]
    frac = float(np.clip(frac, 0.0, 1.0)) if np.isfinite(frac) else 0.0
    canvas[:height] = track
    canvas[:height, : int(round(frac * w))] = fill


# --------------------------------------------------------------------------------------------- text
_FONT_ROWS = {
    "0": "111 101 101 101 111", "1": "010 110 010 010 111", "2": "111 001 111 100 111",
    "3": "111 001 111 001 111", "4": "101 101 111 001 001", "5": "111 100 111 001 111",
    "6": "111 100 111 101 111", "7": "111 001 001 001 001", "8": "111 101 111 101 111",
    "9": "111 101 111 001 111", "A": "010 101 111 101 101", "B": "110 101 110 101 110",
    "C": "011 100 100 100 011", "D": "110 101 101 101 110", "E": "111 100 110 100 111",
    "F": "111 100 110 100 100", "G": "011 100 101 101 011", "H": "101 101 111 101 101",
    "I": "111 010 010 010 111", "J": "001 001 001 101 010", "K": "101 101 110 101 101",
    "L": "100 100 100 100 111", "M": "101 111 111 101 101", "N": "110 101 101 101 101",
    "O": "010 101 101 101 010", "P": "110 101 110 100 100", "Q": "010 101 101 110 011",
    "R": "110 101 110 101 101", "S": "011 100 010 001 110", "T": "111 010 010 010 010",
    "U": "101 101 101 101 111", "V": "101 101 101 101 010", "W": "101 101 111 111 101",
    "X": "101 101 010 101 101", "Y": "101 101 010 010 010", "Z": "111 001 010 100 111",
    "/": "001 001 010 100 100", "-": "000 000 111 000 000", "=": "000 111 000 111 000",
    ":": "000 010 000 010 000", ".": "000 000 000 000 010", " ": "000 000 000 000 000",
}
_FONT = {ch: np.array([[c == "1" for c in row] for row in rows.split()]) for ch, rows in _FONT_ROWS.items()}


def text_size(s: str, scale: int = 1) -> tuple[int, int]:
    """Width and height in pixels of ``s`` drawn by ``text`` (3x5 glyphs, one column of spacing)."""
    return (4 * len(s) - 1) * scale if s else 0, 5 * scale


def text(canvas: np.ndarray, x: float, y: float, s: str, color: Color, scale: int = 1) -> None:
    """Draw ``s`` with a 3x5 pixel font, top-left corner at pixel ``(x, y)``, clipped to the canvas.

    Letters are drawn upper-case; characters outside ``0-9 A-Z / - = : .`` and space are left blank.
    """
    if not s or not (np.isfinite(x) and np.isfinite(y)):
        return
    scale = max(int(scale), 1)
    mask = np.zeros((5, 4 * len(s) - 1), dtype=bool)
    for i, ch in enumerate(s.upper()):  # per character of a short label
        glyph = _FONT.get(ch)
        if glyph is not None:
            mask[:, 4 * i : 4 * i + 3] = glyph
    mask = mask.repeat(scale, axis=0).repeat(scale, axis=1)
    h, w = canvas.shape[:2]
    x, y = int(round(x)), int(round(y))
    r0, c0 = max(y, 0), max(x, 0)
    r1, c1 = min(y + mask.shape[0], h), min(x + mask.shape[1], w)
    if r0 < r1 and c0 < c1:
        canvas[r0:r1, c0:c1][mask[r0 - y : r1 - y, c0 - x : c1 - x]] = color
