"""Observation engine of HCT: computes ``HCTSim.observations`` and ``HCTSim.state`` from the sim's arrays.

The layouts (every offset and what it holds) are part of the env's specification, in the docstring of
:mod:`cg_envs.core.hct_sim`; this module builds exactly those arrays, fast, and changes no sim state.

Both column blocks of the observation are built with gathers into preallocated buffers and one arithmetic pass
with long inner loops: ufuncs over small strided per-entity records (inner loops of 2-4 elements) were measured
2-3x slower here, and fresh temporaries of this size cost page faults.

* Front (own features, cargos, destinations; ``o_w`` columns), feature-major per slot: a worker table
  ``(B, K, N)`` with rows ``pos, vel, one-hot, -pos, 0`` is gathered along ``K`` into the front columns, and
  the slot table (time, cargo and destination features) is added.
* Others (``(N - 1)(d + 2)`` columns): records ``[pos, attached, alive]`` (rows ``0..N-1``), ``[pos, 0, 0]``
  (rows ``N..2N-1``) and a zero record (row ``2N``) per slot; the block is ``rec[plus] - rec[minus]`` with
  ``plus = other j``, ``minus = N + i``, both pointing at the zero record where ``j`` is destroyed. The index
  tables are rebuilt only for slots whose ``alive`` changed (deliveries, resets, or a hand edit).

The constant tables (:class:`HCTObsIndex`) depend on the config only and are shared by a sim and its subsets;
the scratch buffers (:class:`HCTObserver`) are per sim, sized by its slot count.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from cg_envs.core.hct_sim import HCTConfig, HCTSim


class HCTObsIndex:
    """The constant index tables of one config (built once; loops here run at construction only).

    Attributes:
        offsets: start column of each observation block (``"own_pos"``, ``"own_vel"``, ``"attached"``,
            ``"time"``, ``"cargos"``, ``"destinations"``, ``"others"``).
        front_cols: worker-table row feeding each front column, shape ``(o_w,)`` int64.
        onehot_ids: cargo ids broadcast against ``attached_to``, shape ``(1, C, 1)`` int64.
        others: the other workers of worker ``i`` in index order, shape ``(N, N - 1)`` intp.
        own_rows: record row ``N + i`` of worker ``i``, repeated, shape ``(N, N - 1)`` intp.
    """

    def __init__(self, config: HCTConfig) -> None:
        N, C, d = config.n_workers, config.n_cargos, config.dim
        o_c = 2 * d + C + 1
        o_d = o_c + C * (d + 4)
        o_w = o_d + C * d
        self.offsets = {"own_pos": 0, "own_vel": d, "attached": 2 * d, "time": 2 * d + C, "cargos": o_c,
                        "destinations": o_d, "others": o_w}
        # worker table rows: pos 0..d-1, vel d..2d-1, one-hot 2d..2d+C-1, -pos 2d+C..3d+C-1, zero 3d+C
        neg, zero = 2 * d + C, 3 * d + C
        cols = np.full(o_w, zero, dtype=np.int64)
        cols[: 2 * d + C] = np.arange(2 * d + C)
        for c in range(C):
            cols[o_c + c * (d + 4) : o_c + c * (d + 4) + d] = np.arange(neg, neg + d)
            cols[o_d + c * d : o_d + (c + 1) * d] = np.arange(neg, neg + d)
        self.front_cols = cols
        self.onehot_ids = np.arange(C)[None, :, None]
        others = [[j for j in range(N) if j != i] for i in range(N)]
        self.others = np.array(others, dtype=np.intp).reshape(N, N - 1)
        self.own_rows = np.repeat(N + np.arange(N, dtype=np.intp), N - 1).reshape(N, N - 1)


class HCTObserver:
    """Scratch buffers of ``B`` slots and the code that fills observations and states from an ``HCTSim``.

    The buffers (two index tables and two gather buffers dominate) take about ``N (N - 1)(8 (d + 2) + 16)``
    bytes per slot (118 KB for the defaults, 120 MB at ``B = 1024``); ``observations`` is fastest per agent
    around ``B = 64`` on a 2-core box.

    Args:
        index: the config's constant tables.
        config: the sim's config.
        n_envs: slot count ``B``.
    """

    def __init__(self, index: HCTObsIndex, config: HCTConfig, n_envs: int) -> None:
        B, N, C, d = n_envs, config.n_workers, config.n_cargos, config.dim
        self.index, self.config = index, config
        o_w = index.offsets["others"]
        self._worker_table = np.zeros((B, 3 * d + C + 1, N), dtype=np.float32)
        self._front = np.empty((B, o_w, N), dtype=np.float32)
        self._slot_table = np.zeros((B, o_w), dtype=np.float32)
        self._records = np.zeros((B, 2 * N + 1, d + 2), dtype=np.float32)
        self._idx_plus = np.empty((B, N, N - 1), dtype=np.intp)
        self._idx_minus = np.empty((B, N, N - 1), dtype=np.intp)
        self._idx_alive = np.zeros((B, N), dtype=bool)  # the alive pattern the index tables were built for
        self._idx_valid = np.zeros(B, dtype=bool)
        self._gather_plus = np.empty((B, N, N - 1, d + 2), dtype=np.float32)
        self._gather_minus = np.empty((B, N, N - 1, d + 2), dtype=np.float32)

    def _refresh_pair_index(self, alive: np.ndarray) -> None:
        """Point the others-block gathers of destroyed workers at the zero record, for slots that changed.

        Args:
            alive: the sim's ``alive``, shape ``(B, N)`` bool.
        """
        changed = np.flatnonzero((alive != self._idx_alive).any(1) | ~self._idx_valid)
        if changed.size == 0:
            return
        N = alive.shape[1]
        others = self.index.others
        alive = alive[changed]
        seen = alive[:, others]  # (S, N, N - 1): is the other worker alive
        base = (changed * (2 * N + 1))[:, None, None]
        self._idx_plus[changed] = np.where(seen, others, 2 * N) + base
        self._idx_minus[changed] = np.where(seen, self.index.own_rows, 2 * N) + base
        self._idx_alive[changed] = alive
        self._idx_valid[changed] = True

    def observations(self, sim: HCTSim, out: np.ndarray | None = None) -> np.ndarray:
        """Egocentric observation of every worker (layout in the :mod:`cg_envs.core.hct_sim` docstring).

        Args:
            sim: the sim these buffers were sized for (``B`` slots).
            out: optional ``(B, N, obs_dim)`` float32 array to write into (saves the allocation).

        Returns:
            Shape ``(B, N, obs_dim)`` float32: ``out``, or a new array.
        """
        cfg = self.config
        B, N, C, d = sim.n_envs, cfg.n_workers, cfg.n_cargos, cfg.dim
        off = self.index.offsets
        o_c, o_d, o_w = off["cargos"], off["destinations"], off["others"]
        if out is None:
            out = np.empty((B, N, sim.obs_dim), dtype=np.float32)
        elif out.shape != (B, N, sim.obs_dim) or out.dtype != np.float32:
            raise ValueError(f"out must be float32 of shape {(B, N, sim.obs_dim)}, got {out.dtype} {out.shape}")

        # front block: own features, cargos and destinations relative to the worker
        slot = self._slot_table
        slot[:, off["time"]] = sim.t / cfg.max_cycles
        cargo_rec = slot[:, o_c:o_d].reshape(B, C, d + 4)
        cargo_rec[..., :d] = sim.cargo_pos
        cargo_rec[..., d:] = sim.cargo_features
        slot[:, o_d:o_w] = sim.dest_pos.reshape(B, C * d)
        wt = self._worker_table
        wt[:, :d] = sim.worker_pos.transpose(0, 2, 1)
        wt[:, d : 2 * d] = sim.worker_vel.transpose(0, 2, 1)
        # the one-hot is written feature-major straight into the table (not via sim.attached_onehot, which
        # is worker-major and would need a temporary)
        np.equal(sim.attached_to[:, None, :], self.index.onehot_ids, out=wt[:, 2 * d : 2 * d + C])
        np.negative(wt[:, :d], out=wt[:, 2 * d + C : 3 * d + C])
        np.take(wt, self.index.front_cols, axis=1, out=self._front, mode="clip")
        np.add(self._front.transpose(0, 2, 1), slot[:, None, :], out=out[:, :, :o_w])

        # others block: every other worker's record relative to the worker (zeros if destroyed)
        alive = sim.alive
        if N > 1:
            self._refresh_pair_index(alive)
            rec = self._records
            rec[:, :N, :d] = sim.worker_pos
            np.logical_and(sim.attached_to >= 0, alive, out=rec[:, :N, d])
            rec[:, :N, d + 1] = alive
            rec[:, N : 2 * N, :d] = rec[:, :N, :d]
            flat = rec.reshape(B * (2 * N + 1), d + 2)
            # mode="clip": the indices are always in range, and it lets take write straight into the buffer
            np.take(flat, self._idx_plus, axis=0, out=self._gather_plus, mode="clip")
            np.take(flat, self._idx_minus, axis=0, out=self._gather_minus, mode="clip")
            np.subtract(self._gather_plus.reshape(B, N, -1), self._gather_minus.reshape(B, N, -1),
                        out=out[:, :, o_w:])
        if not alive.all():
            out[~alive] = 0.0  # a destroyed worker's own row
        return out

    @staticmethod
    def state(sim: HCTSim) -> np.ndarray:
        """Global entity table, flattened (layout in the :mod:`cg_envs.core.hct_sim` docstring).

        Args:
            sim: any HCT sim (the state needs no scratch buffers).

        Returns:
            Shape ``(B, state_dim)`` float32.
        """
        cfg = sim.config
        B, C = sim.n_envs, cfg.n_cargos
        alive = sim.alive[..., None]
        workers = np.concatenate([sim.worker_pos, sim.worker_vel, sim.attached_onehot, alive], axis=-1)
        workers *= alive
        cargos = np.concatenate([sim.cargo_pos, sim.cargo_vel, sim.cargo_features], axis=-1)
        parts = [(sim.t / cfg.max_cycles)[:, None], workers.reshape(B, -1), cargos.reshape(B, -1),
                 sim.dest_pos.reshape(B, C * cfg.dim)]
        return np.concatenate(parts, axis=1).astype(np.float32)
