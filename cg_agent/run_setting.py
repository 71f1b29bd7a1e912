"""A run's *setting*: the config fields in which it differs from its method's embedded default on its env.

``cg-agent compare`` groups runs by ``(env, method, setting)``, so that a run with an addition of ours (the
intercept bonus, another ``n_clusters``, a changed hyperparameter) never lands in the same row as the paper's
setting: the row says exactly what differs ("default" when nothing does). The rule is mechanical on purpose;
nobody has to remember to label a run.

Fields that only say how long or how often a run does something, not what it learns, are left out
(``IGNORED_KEYS``): the seed (seeds of one setting are grouped), the budgets, the evaluation and checkpoint
periods and the torch thread count. The number of evaluation episodes is left out too, because ``compare``
already refuses runs of one env evaluated on different numbers of episodes.

The default is today's embedded config of the run's method (``Method.config_data(env, None, [])``, resolved
and validated the way a run's ``config.json`` was written), so a run made before a default changed shows that
field as a difference, and a run made before a field existed shows it as ``key=<absent>`` (what the code of
that time did there is not recorded, so it is not guessed): the row is labelled with what the run wrote. The
exception is ``ADDED_FIELDS``: fields added with a value that does exactly what the code did before they
existed, so a run without the key did that, and it is read with that value (the default for most; the
independent heads for ``policy.heads``, which shows as a difference). And a field the run's own config leaves
unread (``UNREAD_WHEN``: the no-op fields under the independent heads) is no difference: two runs that differ
only there trained the same way.
"""

from __future__ import annotations

import json
from typing import Any

IGNORED_KEYS = frozenset({"env", "method", "seed", "episodes", "minutes", "eval_every", "eval_episodes",
                          "checkpoint_every", "torch_threads"})
"""Flattened config keys that do not make a different setting (bookkeeping, not what is learnt)."""

ADDED_FIELDS = {"ppo.discount": "decision", "ppo.normalize_advantage": True, "ppo.lr_decay_start": 0,
                "ppo.lr_decay_end": 0, "ppo.ent_final": None, "policy.noop": "explicit",
                "policy.heads": "independent"}
"""Flattened keys added after runs were made, each with the value that reproduces exactly what the code did
before it existed; a run lacking the key is read with that value. ``ppo.discount``: gamma per decision (SB3's
GAE, the only discount there was); ``ppo.normalize_advantage``: SB3's default, which the code used; the decay
window ``ppo.lr_decay_start`` / ``lr_decay_end``: 0, unused without a decay, and there was none;
``ppo.ent_final``: None, a constant entropy coefficient, the only one there was;
``policy.noop``: the explicit no-op, the only one the autoregressive heads had (unused by independent heads);
``policy.heads``: the independent heads, the only ones there were (not today's autoregressive default, so such
a run shows ``policy.heads="independent"``). Not here: ``policy.noop_bias`` (before it the autoregressive
heads' no-op bias started at PyTorch's random init, which no value of the field reproduces)."""

UNREAD_WHEN = {("policy.heads", "independent"): ("policy.noop", "policy.noop_bias")}
"""``(key, value) -> keys``: with that value of ``key`` the run never reads those keys, so they are not
differences. The independent heads do nothing by ``src == dst`` and have no no-op logit to bias."""

DEFAULT_SETTING = "default"
"""The setting of a run whose config equals its method's embedded default on its env."""


def flat_config(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested config dict as ``{"section.field": value}`` (empty sections stay as one key)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict) and v:
            out.update(flat_config(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def _show(value: Any) -> str:
    """A value as it would be typed after ``--set key=``: JSON, lists without spaces."""
    return json.dumps(value, separators=(",", ":"))


def setting_diff(config: dict[str, Any], default: dict[str, Any]) -> list[str]:
    """The ``key=value`` items (the run's values) of ``config`` that differ from ``default``, sorted by key.

    Args:
        config: a run's resolved config (``config.json``), nested.
        default: the method's default config on the same env, resolved the same way, nested.

    Returns:
        ``["cg.n_clusters=5", "env_kwargs.reward_mode=\\"intercept_bonus\\""]``-style items; a key the run
        lacks shows as ``key=<absent>``.
    """
    ref = flat_config(default)
    run = {**{k: v for k, v in ADDED_FIELDS.items() if k in ref}, **flat_config(config)}
    unread = {k for (key, value), keys in UNREAD_WHEN.items() if key in run and run[key] == value for k in keys}
    keys = sorted(k for k in set(run) | set(ref)
                  if k not in IGNORED_KEYS and k not in unread and run.get(k) != ref.get(k))
    return [f"{k}={_show(run[k]) if k in run else '<absent>'}" for k in keys]


def run_setting(config: dict[str, Any], method: str, env: str) -> str:
    """The setting label of a run: ``"default"`` or its differences joined by ``", "``.

    Args:
        config: the run's ``config.json``.
        method: the run's method name (``summary.json``'s ``method``).
        env: the run's env name.

    Returns:
        The label; ``"unknown (method NAME not installed)"`` when the method cannot be loaded here, so that
        its default is unknown.
    """
    from cg_agent.methods import get_method

    try:
        m = get_method(method)
    except ValueError:
        return f"unknown (method {method} not installed)"
    default = m.load_config(env).to_dict()
    # what the run wrote, not a re-validated copy: re-validating would fill a field added since the run was
    # made with today's default and hide that the run predates it (it shows as ``key=<absent>``)
    diff = setting_diff(config, default)
    return ", ".join(diff) if diff else DEFAULT_SETTING
