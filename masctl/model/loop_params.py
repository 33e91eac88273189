"""The parameter set inside the compiled loop: `LoopParams`, a JAX pytree with one attribute per
entry of the parameter registry (`masctl.params.PARAMETERS`), built by `loop_params`.

Kept apart from `masctl.params` because registering a pytree imports JAX, and the registry is
read host-side (sweep files, results folders, help) where JAX is not needed.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import jax

from masctl.params import PARAMETERS


@jax.tree_util.register_pytree_node_class
class LoopParams:
    """Every traced parameter as the compiled loop reads it (arrays batch-last, ``(M, B)`` or
    broadcastable to it), one attribute per entry of `PARAMETERS` in its order; per-state
    gains are tuples over k = 1..n; plus the relaxed trigger's ``temperature``
    (`masctl.model.relaxed` only). A pytree whose leaves follow that order."""

    __slots__ = ("_values",)

    def __init__(self, values: Mapping[str, Any]):
        object.__setattr__(self, "_values", dict(values))

    def __getattr__(self, name: str) -> Any:
        try:
            return self._values[name]
        except KeyError:
            raise AttributeError(name) from None

    @property
    def _fields(self) -> tuple[str, ...]:
        return tuple(self._values)

    def _replace(self, **changes: Any) -> LoopParams:
        return LoopParams({**self._values, **changes})

    def tree_flatten(self):
        return tuple(self._values.values()), tuple(self._values)

    @classmethod
    def tree_unflatten(cls, names, children):
        return cls(dict(zip(names, children)))


def loop_params(leaves: Mapping[str, Any], n_states: int, temperature: Any = None) -> LoopParams:
    """Group flat leaves (already batch-last) into `LoopParams`: ``c1 .. cn`` become ``c``."""
    values = {}
    for spec in PARAMETERS:
        if spec.per_state:
            values[spec.name] = tuple(leaves[f"{spec.name}{k}"] for k in range(1, n_states + 1))
        else:
            values[spec.name] = leaves[spec.name]
    return LoopParams({**values, "temperature": temperature})


__all__ = ["LoopParams", "loop_params"]
