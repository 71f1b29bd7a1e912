"""HCT, version 0 (the specification is the docstring of :mod:`cg_envs.hct`)."""

from cg_envs.hct import HCTParallelEnv, env, parallel_env, raw_env

__all__ = ["HCTParallelEnv", "env", "parallel_env", "raw_env"]
