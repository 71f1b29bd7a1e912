"""SB3 ``VecEnv`` plumbing shared by vector envs whose slots all live in one batched core.

``CGVecEnv`` and ``AgentVecEnv`` keep every slot in one object, so attribute and method access is the same
for each slot. Nothing is imported from SB3 here (``cg_envs`` stays free of torch); the classes using the
mixin also subclass SB3's ``VecEnv``, which provides ``_get_indices``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # for the type checker only: what the mixin extends (its users also subclass VecEnv)
    from stable_baselines3.common.vec_env import VecEnv as _VecEnvBase
else:
    _VecEnvBase = object


class SharedCoreVecEnvMixin(_VecEnvBase):
    """``seed``, ``close``, ``get_attr``, ``set_attr``, ``env_method``, ``env_is_wrapped`` for one shared core."""

    def seed(self, seed: int | None = None):
        """SB3's ``VecEnv.seed`` (the next ``reset`` seeds slot ``b`` with ``seed + b``), checking ``seed`` now
        rather than at that ``reset``, where the error would point at the wrong call."""
        from cg_envs.core.batched import check_seed

        check_seed(seed)
        return super().seed(seed)

    def close(self) -> None:
        """Nothing to release (no subprocesses)."""

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """The attribute of this env, once per requested slot (all slots share one core)."""
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set an attribute on this env (shared by every slot)."""
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        """Call a method of this env once per requested slot."""
        return [getattr(self, method_name)(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices=None) -> list[bool]:
        """No slot is a wrapped Gymnasium env."""
        return [False for _ in self._get_indices(indices)]
