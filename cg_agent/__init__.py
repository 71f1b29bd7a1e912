"""CG-MARL: the Cooperation Graph method.

Importing the package registers the Gymnasium ids of its single-controller envs (``cg_agent/AII-CG-v0``,
``cg_agent/HCT-CG-v0``; see :mod:`cg_agent.registration`); it does not import torch.
"""

from cg_agent.registration import register_envs

register_envs()
