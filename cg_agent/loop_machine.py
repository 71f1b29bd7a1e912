"""Which machine trained which part of a run: ``summary.json``'s ``machines``.

A budget in minutes, and every "within N minutes" figure, depends on the machine and its load: the same
config trains ~1.8x the episodes per minute on one 2-core box as on another. A run that is resumed elsewhere
(``--resume`` on another box, or a sweep carried by ``--records``) has several. So each start or resume of the
training loop notes the machine in the loop state (saved with every checkpoint); a resume on the same machine
adds nothing, one on another machine adds a segment that begins at its update.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

MACHINE_KEYS = ("cpu", "logical_cores", "usable_cores", "platform", "python", "torch", "torch_threads")
"""The fields that identify a machine (a segment's other fields say where it begins and how loaded it was)."""


def cpu_model() -> str:
    """The CPU's model name (Linux's ``/proc/cpuinfo``; elsewhere ``platform.processor()``), or "unknown"."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine_info() -> dict[str, Any]:
    """This machine as plain JSON values: ``MACHINE_KEYS`` and ``load_1min`` (the load average now, or None).

    ``usable_cores`` is the cores this process may run on (a container or ``taskset`` can give fewer than
    ``logical_cores``); ``torch_threads`` is torch's intra-op thread count.
    """
    import torch

    affinity = getattr(os, "sched_getaffinity", None)
    try:
        load = round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):
        load = None
    return {
        "cpu": cpu_model(),
        "logical_cores": os.cpu_count(),
        "usable_cores": len(affinity(0)) if affinity is not None else os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        "load_1min": load,
    }


def note_machine(state: dict[str, Any], info: dict[str, Any] | None = None) -> None:
    """Add this machine to ``state["machines"]`` unless the last segment is on the same machine.

    Args:
        state: the loop state (fresh or a checkpoint's; one from before this record has no ``machines``: its
            earlier segments are unknown and the list starts here).
        info: the machine (``machine_info()`` when None).
    """
    info = machine_info() if info is None else info
    machines = state.setdefault("machines", [])
    if machines and all(machines[-1].get(k) == info.get(k) for k in MACHINE_KEYS):
        return
    machines.append({"from_update": state["update"], "from_wall_seconds": round(state["wall_seconds"], 1), **info})
