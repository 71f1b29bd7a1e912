"""Second-order point-mass kinematics shared by both benchmarks.

One update, applied in place to batch-first arrays:

    v <- v * (1 - damping) + (F / m) * dt
    v <- v * min(1, max_speed / |v|)        (full-dimensional norm)
    x <- x + v * dt

The terminal speed under a constant force is ``(F / m) * dt / damping``.
"""

from __future__ import annotations

import numpy as np


def sq_norm(v: np.ndarray) -> np.ndarray:
    """Squared norm over the last axis, shape ``(...)``; one pass per coordinate (D is 2 or 3), which was
    measured 2-3x faster than ``einsum`` at these shapes."""
    out = v[..., 0] * v[..., 0]
    for k in range(1, v.shape[-1]):  # a loop over coordinates
        out += v[..., k] * v[..., k]
    return out


def pairwise_sq_dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared distances between every pair of rows, ``a (B, M, D)`` x ``b (B, K, D)`` -> ``(B, M, K)``."""
    diff = a[:, :, None, 0] - b[:, None, :, 0]
    out = diff * diff
    for k in range(1, a.shape[-1]):  # a loop over coordinates
        np.subtract(a[:, :, None, k], b[:, None, :, k], out=diff)
        diff *= diff
        out += diff
    return out


def clip_unit_norm(u: np.ndarray) -> np.ndarray:
    """Scale every action vector whose norm exceeds 1 back to unit norm (the paper: "normalised compulsorily").

    Args:
        u: actions, shape ``(..., D)``.

    Returns:
        A new array of the same shape, float64, every row with norm <= 1.
    """
    u = np.asarray(u, dtype=np.float64)
    with np.errstate(over="ignore"):  # overflow is handled below
        norm = np.sqrt(sq_norm(u))
    scale = np.where(norm > 1.0, 1.0 / np.maximum(norm, 1e-300), 1.0)
    out = u * scale[..., None]
    if not np.isfinite(norm).all():
        # a finite component above ~1e154 overflows the squared norm to inf, and 1/inf would zero the force:
        # divide those rows by their largest |component| first (their norm is far above 1, so they get unit norm)
        big = ~np.isfinite(norm)
        v = u[big] / np.abs(u[big]).max(axis=-1, keepdims=True)
        out[big] = v / np.sqrt(sq_norm(v))[..., None]
    return out


def unit(v: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """Zero-safe unit vectors: rows with norm at most ``eps`` stay zero.

    Args:
        v: vectors, shape ``(..., D)``.
        eps: norms up to this are treated as zero.

    Returns:
        Unit vectors, shape ``(..., D)``, a new array.
    """
    norm = np.sqrt(sq_norm(v))
    norm[norm <= eps] = np.inf  # 1 / inf = 0: short rows stay zero (2-3x faster than np.where here)
    return v * np.reciprocal(norm, out=norm)[..., None]


def integrate(
    pos: np.ndarray,
    vel: np.ndarray,
    force: np.ndarray,
    *,
    mass: float,
    dt: float,
    damping: float,
    max_speed: float,
) -> None:
    """Advance movers one step in place.

    Args:
        pos: positions, shape ``(B, M, D)``, updated in place.
        vel: velocities, shape ``(B, M, D)``, updated in place.
        force: forces, shape ``(B, M, D)``.
        mass: mass of every mover.
        dt: time step.
        damping: fraction of velocity lost per step.
        max_speed: speed cap on the full-dimensional norm.
    """
    vel *= 1.0 - damping
    vel += force * (dt / mass)
    speed = np.sqrt(sq_norm(vel))
    over = speed > max_speed
    if over.any():
        vel *= np.where(over, max_speed / np.maximum(speed, 1e-300), 1.0)[..., None]
    pos += vel * dt
