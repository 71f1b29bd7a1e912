"""The choices of the policy's config that the config validates and the policy builds from, without torch.

The config (``cg_agent.train_config``, read by the CLI before torch is imported) validates ``policy.heads`` and
``policy.noop`` against these tuples and the policy (``cg_agent.policy``, ``cg_agent.adjustment_distribution``)
builds from them, so the lists cannot disagree.
"""

from __future__ import annotations

HEADS = ("autoregressive", "independent")
"""The adjustment heads: a source, then a destination given it; or four independent categoricals."""

NOOPS = ("explicit", "self_move")
"""How a half does nothing: its own choice beside the sources ("explicit"), or a move from a source to itself
("self_move", the paper's ``mu``)."""
