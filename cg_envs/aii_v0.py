"""AII, version 0 (the specification is the docstring of :mod:`cg_envs.aii`)."""

from cg_envs.aii import AIIParallelEnv, env, parallel_env, raw_env

__all__ = ["AIIParallelEnv", "env", "parallel_env", "raw_env"]
