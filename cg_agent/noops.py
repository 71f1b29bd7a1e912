"""The ways a half of an autoregressive adjustment can do nothing, in a module without torch.

The config (``cg_agent.train_config``, read by the CLI before torch is imported) validates
``policy.noop`` against this tuple and the distribution (``cg_agent.adjustment_distribution``) builds its
choices from it, so the two cannot disagree.
"""

from __future__ import annotations

NOOPS = ("explicit", "self_move")
"""How a half does nothing: its own choice beside the sources ("explicit"), or a move from a source to itself
("self_move", the paper's ``mu``)."""
