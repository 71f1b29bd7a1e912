"""What a sweep runs: its specification (command line or TOML file) expanded into trials, one resolved config
each (of the sweep's method, CG-MARL's ``TrainConfig`` by default), named from its settings and seed.

A grid is a product of settings, ``{"cg.n_clusters": [3, 4, 6], "cg.t_deg": [25]}``; a sweep runs the union
of one or more grids (a cell in two grids runs once), times its seeds. A trial's config is resolved as
``cg-agent train --method METHOD`` resolves one: the embedded config of the env (or ``config``), then the sweep's fixed
``--set`` overrides, then the trial's grid settings, then its seed and the sweep's budget. Before the user's
overrides, a sweep sets ``checkpoint_every = 1`` (a trial killed at any moment loses at most one update) and
``torch_threads = 1`` (one torch thread per concurrent trial).

The sweep file (``cg-agent sweep --file FILE``), every key optional except ``grid``::

    method = "cg_marl"                 # any registered method (cg-agent methods)
    env = "hct"
    seeds = "0-2"                      # or [0, 1, 2]
    minutes = 45                       # or episodes = 50000 (or both: whichever is spent first)
    config = "my_hct.toml"             # base config, relative to this file (default: the embedded one)
    set = ["eval_every = 4"]           # fixed overrides of every trial

    [[grid]]                           # the n_clusters ablation
    "cg.n_clusters" = [3, 4, 6, 8, 10]
    "cg.t_deg" = [25]

    [[grid]]                           # the t_deg ablation (its K=6, T=25 cell is the one above)
    "cg.n_clusters" = [6]
    "cg.t_deg" = [5, 10, 15, 25]

A single ``[grid]`` table is one grid. Trial directories are ``<cell>/seed<S>``, where the cell joins the
settings in key order, ``cg.n_clusters=3__cg.t_deg=25`` (``base`` for a sweep over seeds only).
"""

from __future__ import annotations

import itertools
import json
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cg_agent.methods import DEFAULT_METHOD, get_method

SWEEP_DEFAULTS = ["checkpoint_every=1", "torch_threads=1"]
"""Overrides every trial starts from (before the sweep's own ``set``)."""

FILE_KEYS = {"method", "env", "seeds", "episodes", "minutes", "config", "set", "grid"}
"""The keys a sweep file may hold."""


class SweepError(ValueError):
    """A sweep specification, sweep directory or trial that cannot be run as asked."""


@dataclass
class SweepSpec:
    """A sweep: grids of settings, seeds, one budget and the base config every trial shares."""

    env: str | None
    """Benchmark: "aii" or "hct" (None: the one ``config`` names)."""
    grids: list[dict[str, list[Any]]]
    """Products of settings (dotted config keys -> values); the sweep runs their union."""
    seeds: list[int]
    """Seeds of every cell."""
    episodes: int | None = None
    """Budget of each trial in completed training episodes."""
    minutes: float | None = None
    """Budget of each trial in wall-clock minutes of training."""
    config: str | None = None
    """Base TOML config, or the name of an embedded preset (None: the embedded config of ``env``)."""
    overrides: list[str] = field(default_factory=list)
    """``key=value`` overrides of every trial (``--set``)."""
    method: str = DEFAULT_METHOD
    """The registered method every trial trains (``cg_agent.methods``)."""

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-ready), as written to ``sweep.json``."""
        return {"method": self.method, "env": self.env, "grids": self.grids, "seeds": self.seeds,
                "episodes": self.episodes, "minutes": self.minutes, "config": self.config, "set": self.overrides}


@dataclass
class Trial:
    """One run of the sweep: a cell of the grid and a seed."""

    cell: str
    """Name of the cell, from its settings."""
    settings: dict[str, Any]
    """The cell's settings (dotted keys)."""
    seed: int
    """Run seed."""
    config: dict[str, Any] | None
    """The resolved config (the method's config class) as a dict; None when it is invalid (see ``error``)."""
    error: str | None = None
    """Why the config could not be resolved (the trial fails without running)."""

    @property
    def name(self) -> str:
        """The trial's directory under the sweep directory."""
        return f"{self.cell}/seed{self.seed}"


def parse_seeds(text: str | list[int] | int) -> list[int]:
    """Seeds from ``"0-2"``, ``"0,3,5-6"``, a list or one integer, in order, without repeats.

    Raises:
        SweepError: an unreadable range, a negative seed, or no seed.
    """
    if isinstance(text, bool):
        raise SweepError(f"seeds must be integers, got {text!r}")
    if isinstance(text, int):
        items: list[Any] = [text]
    elif isinstance(text, list):
        items = text
    else:
        items = [part.strip() for part in str(text).split(",") if part.strip()]
    seeds: list[int] = []
    for item in items:
        if isinstance(item, int) and not isinstance(item, bool):
            values = [item]
        elif isinstance(item, str) and re.fullmatch(r"\d+", item):
            values = [int(item)]
        elif isinstance(item, str) and re.fullmatch(r"\d+-\d+", item):
            lo, hi = (int(v) for v in item.split("-"))
            if hi < lo:
                raise SweepError(f"seed range {item!r} is empty")
            values = list(range(lo, hi + 1))
        else:
            raise SweepError(f"cannot read seeds {text!r}: expected e.g. 0-2 or 0,3,5-6")
        seeds += [s for s in values if s not in seeds]
    if not seeds:
        raise SweepError("give at least one seed")
    return seeds


def parse_grid_arg(text: str) -> tuple[str, list[Any]]:
    """``key=v1,v2,...`` -> ``(key, [v1, v2, ...])``; values are TOML literals (``3,4,6``, ``"a","b"``,
    ``[64,64],[128,128]``), or bare words split at commas (``lead_pursuit,arrive_together``).

    Raises:
        SweepError: no ``=``, no key or no value.
    """
    if "=" not in text:
        raise SweepError(f"--grid expects key=v1,v2,..., got {text!r}")
    key, raw = (part.strip() for part in text.split("=", 1))
    if not key or not raw:
        raise SweepError(f"--grid expects key=v1,v2,..., got {text!r}")
    try:
        values = tomllib.loads(f"v = [{raw}]")["v"]
    except tomllib.TOMLDecodeError:
        values = [v.strip() for v in raw.split(",") if v.strip()]
    return key, values


def spec_from_args(env: str | None, grid_args: list[str], seeds: str | None, episodes: int | None,
                   minutes: float | None, config: str | None, overrides: list[str],
                   file: str | None = None, method: str | None = None) -> SweepSpec:
    """A ``SweepSpec`` from the command line, optionally over a sweep file (command-line values win; ``--set``
    adds to the file's ``set``; the grid comes from one place only).

    Raises:
        SweepError: an unknown key in the file, a grid both in the file and on the command line, neither an
            env nor a config, no budget.
        FileNotFoundError: the sweep file does not exist.
    """
    data: dict[str, Any] = {}
    base = Path.cwd()
    if file is not None:
        path = Path(file)
        try:
            data = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise SweepError(f"sweep file {path} is not valid TOML: {exc}") from None
        unknown = sorted(set(data) - FILE_KEYS)
        if unknown:
            raise SweepError(f"unknown key(s) {unknown} in sweep file {path}; allowed: {sorted(FILE_KEYS)}")
        base = path.parent
    if grid_args and "grid" in data:
        raise SweepError("give the grid in the sweep file or with --grid, not both")
    if grid_args:
        grid: dict[str, list[Any]] = {}
        for text in grid_args:
            key, values = parse_grid_arg(text)
            if key in grid:
                raise SweepError(f"--grid {key} given twice")
            grid[key] = values
        grids = [grid]
    else:
        raw_grid = data.get("grid", {})
        grids = raw_grid if isinstance(raw_grid, list) else [raw_grid]
        for g in grids:
            if not isinstance(g, dict) or not all(isinstance(v, list) for v in g.values()):
                raise SweepError('each grid maps a key to a list of values, e.g. "cg.t_deg" = [5, 15, 25]')
    env = env if env is not None else data.get("env")
    file_config = data.get("config")
    if config is None and file_config is not None:
        config = str(base / file_config) if (base / file_config).exists() else file_config  # or a preset
    if env is None and config is None:
        raise SweepError("give --env or --config, on the command line or in the sweep file")
    file_set = data.get("set", [])
    if not isinstance(file_set, list) or not all(isinstance(s, str) for s in file_set):
        raise SweepError('set in a sweep file is a list of "key=value" strings')
    spec = SweepSpec(
        env=env,
        grids=grids,
        seeds=parse_seeds(seeds if seeds is not None else data.get("seeds", [0])),
        episodes=episodes if episodes is not None else data.get("episodes"),
        minutes=minutes if minutes is not None else data.get("minutes"),
        config=config,
        overrides=[*file_set, *overrides],
        method=method if method is not None else data.get("method", DEFAULT_METHOD),
    )
    check_spec(spec)
    return spec


def check_spec(spec: SweepSpec) -> None:
    """Refuse a sweep that cannot be run as one: no budget, seeds or budget swept as settings, empty axes.

    Raises:
        SweepError: as described.
    """
    if spec.episodes is None and spec.minutes is None:
        raise SweepError("give each trial a budget: --episodes N or --minutes M")
    for grid in spec.grids:
        for key, values in grid.items():
            if key in ("seed", "episodes", "minutes", "env"):
                raise SweepError(f"{key!r} cannot be a grid setting (use --seeds, --episodes, --minutes, --env)")
            if not values:
                raise SweepError(f"grid setting {key!r} has no values")


def _text(value: Any) -> str:
    """A setting's value as it appears in a cell name."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (int, float, str)):
        return str(value)
    return json.dumps(value, separators=(",", ":"), sort_keys=True)


def cell_name(settings: dict[str, Any]) -> str:
    """``key=value`` pairs in key order joined by ``__`` (characters unsafe in a path become ``-``)."""
    if not settings:
        return "base"
    parts = [f"{key}={_text(settings[key])}" for key in sorted(settings)]
    return re.sub(r"[^A-Za-z0-9._=+,-]", "-", "__".join(parts))


def _set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    node = data
    parts = key.split(".")
    for k in parts[:-1]:
        node = node.setdefault(k, {})
        if not isinstance(node, dict):
            raise ValueError(f"grid setting {key!r}: {k!r} is not a section")
    node[parts[-1]] = value


def resolve_trial_config(spec: SweepSpec, settings: dict[str, Any], seed: int) -> dict[str, Any]:
    """The resolved config (as a dict) of one trial, validated by the sweep's method.

    Raises:
        ValueError: an unknown key or a bad value (the message names it).
        FileNotFoundError: the base config file does not exist.
    """
    method = get_method(spec.method)
    data = method.config_data(spec.env, spec.config, [*SWEEP_DEFAULTS, *spec.overrides])
    for key, value in settings.items():
        _set_dotted(data, key, value)
    data.update(seed=seed, episodes=spec.episodes, minutes=spec.minutes)
    return method.config_from_dict(data).to_dict()


def expand(spec: SweepSpec) -> list[Trial]:
    """The trials of a sweep in grid order, cells before seeds; a trial whose config is invalid carries the
    error instead of a config.

    Raises:
        SweepError: two different cells whose names collide, or an invalid base config (file or ``set``).
        FileNotFoundError: the base config file does not exist.
    """
    try:
        resolve_trial_config(spec, {}, spec.seeds[0])
    except ValueError as exc:
        raise SweepError(f"the sweep's base config is invalid: {exc}") from None
    cells: dict[str, dict[str, Any]] = {}
    for grid in spec.grids:
        keys = list(grid)
        for values in itertools.product(*(grid[k] for k in keys)):
            settings = dict(zip(keys, values, strict=True))
            name = cell_name(settings)
            if name in cells and cells[name] != settings:
                raise SweepError(f"cells {cells[name]} and {settings} have the same directory name {name!r}")
            cells.setdefault(name, settings)
    if not cells:
        cells["base"] = {}
    trials = []
    for name, settings in cells.items():
        for seed in spec.seeds:
            try:
                trials.append(Trial(name, settings, seed, resolve_trial_config(spec, settings, seed)))
            except ValueError as exc:
                trials.append(Trial(name, settings, seed, None, error=f"{type(exc).__name__}: {exc}"))
    return trials
