"""What CG-MARL is compared with: PPO on raw per-agent actions (``ippo``, ``ippo_independent``, ``mappo``;
``train.py``), the scripted and random floors/ceilings, and the vector envs they train on."""
