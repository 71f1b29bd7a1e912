"""A third method in a few dozen lines: SB3's stock ``MultiInputPolicy`` (an MLP over the flattened
Cooperation-Graph observation, no attention, no autoregressive heads) instead of CG-MARL's attention policy,
trained by the same loop on the same Cooperation-Graph env, with the same evaluation seeds, run directory,
checkpoints and resume. Everything but the config class and the model factory comes from ``cg_method``.

Use it in-process (a notebook, a test)::

    from cg_agent.cli import main
    from cg_agent.methods import register_method
    from stock_policy_method import STOCK_MLP

    register_method(STOCK_MLP)
    main(["train", "--method", "cg_stock_mlp", "--env", "aii", "--episodes", "2000"])

or install it: a package that ships this module declares, in its own ``pyproject.toml``::

    [project.entry-points."cg_marl.methods"]
    cg_stock_mlp = "stock_policy_method:STOCK_MLP"

and then ``cg-agent train --method cg_stock_mlp --env hct --minutes 30``, ``cg-agent evaluate RUN``,
``cg-agent render RUN --gif out.gif``, ``cg-agent compare RUN ...`` and ``cg-agent sweep --method
cg_stock_mlp ...`` work on it like on any built-in method.
"""

from __future__ import annotations

from dataclasses import dataclass

from cg_agent.method_cg import cg_method
from cg_agent.train_config import TrainConfig


@dataclass
class StockMLPConfig(TrainConfig):
    """CG-MARL's run config (env, budgets, ``cg``, ``ppo``); the ``policy`` section is not used."""

    method: str = "cg_stock_mlp"
    """The method's name, saved in ``config.json`` so that ``cg-agent evaluate`` finds the method of the run."""


def make_stock_model(cfg: StockMLPConfig, env):
    """SB3's PPO loss with dual clipping (``cfg.ppo``) on SB3's own ``MultiInputPolicy``."""
    from cg_agent.ppo import DualClipPPO

    return DualClipPPO("MultiInputPolicy", env, **cfg.ppo.algorithm_kwargs(), seed=cfg.seed, device="cpu", verbose=0)


STOCK_MLP = cg_method(
    "cg_stock_mlp",
    "example: SB3's stock MultiInputPolicy (an MLP) on the Cooperation Graph env",
    config_cls=StockMLPConfig,
    model_factory=make_stock_model,
)
"""The method object an entry point or ``register_method`` names."""
