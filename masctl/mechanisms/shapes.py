"""Abstract checks of a plug-in's arrays: what its functions return, for shapes, before any run.

A mechanism's `fires` and `advance` and a plant's `nonlinearity` run inside the compiled loop,
where a wrong shape or dtype broadcasts or casts silently (an ``(M, 1)`` mask fires run 0's
decision in every run, a float mask counts its values as triggers). Each is evaluated here with
`jax.eval_shape` on arrays of a representative size (`SHAPE`: the paper's M = 4 agents and
n = 2 states, B = 2 runs, so that M, B and their transposes differ), on the host and in a trace
of its own, when the plug-in loads (but under ``--help``: `defer_to_run`), and again with a
run's real M, n and batch before that run compiles (`check_shapes`, once per shape; the shipped
mechanisms and plants are never evaluated).
Nothing is computed and nothing is compiled. The verdict is a `ProtocolError` naming the
object, what it returned and what was expected.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from masctl.base.config import ConfigError

#: The shape the checks use: M agents, n states, B runs.
SHAPE = {"M": 4, "n": 2, "B": 2}

#: Whether loading a plug-in evaluates its arrays (`defer_to_run` turns it off).
_AT_LOAD = [True]


def defer_to_run() -> None:
    """Leave the array checks of plug-ins loaded from now on to the start of their first run
    (`check_shapes`): the command line's ``--help``, which lists a plug-in's names and starts
    no JAX, runs nothing that the check would guard."""
    _AT_LOAD[0] = False


def _abstract_params(extra: Sequence[Any], M: int, n: int, B: int, dtype) -> Any:
    """A `LoopParams` of abstract ``(M, B)`` leaves: every registered parameter and ``extra``
    (the specs of a mechanism being checked, not yet registered)."""
    import jax

    from masctl.model.loop_params import LoopParams
    from masctl.params import PARAMETERS

    leaf = jax.ShapeDtypeStruct((M, B), dtype)
    values: dict[str, Any] = {}
    for spec in (*PARAMETERS, *extra):
        values[spec.name] = tuple(leaf for _ in range(n)) if spec.per_state else leaf
    return LoopParams({**values, "temperature": None})


def _describe(tree: Any) -> str:
    """``a float32 array of shape (4, 1)``, or the structure and its first arrays."""
    import jax

    leaves = jax.tree_util.tree_leaves(tree)
    if len(leaves) == 1 and leaves[0] is tree:
        return f"a {tree.dtype} array of shape {tuple(tree.shape)}"
    shown = ", ".join(f"{x.dtype}{list(x.shape)}" for x in leaves[:4])
    more = f", ... ({len(leaves)} arrays)" if len(leaves) > 4 else ""
    return f"{type(tree).__name__} of [{shown}{more}]" if leaves else repr(tree)


def check_mechanism(m: Any, fail, shape: dict[str, int] | None = None) -> None:
    """Evaluate ``m``'s `initial`, `fires` and `advance` abstractly; ``fail(text)`` refuses.

    `fires` must return ``(mask, state)`` with a bool mask of shape ``(M, B)``; `advance` must
    return a state of the structure, shapes and dtypes `initial` gave (the scan carry)."""
    if shape is None and not _AT_LOAD[0]:
        return
    import jax
    import jax.numpy as jnp

    from masctl.mechanisms.base import Step, threshold

    M, n, B = ((shape or SHAPE)[key] for key in ("M", "n", "B"))
    dtype = jnp.float32
    arr = jax.ShapeDtypeStruct((M, B), dtype)
    args = (_abstract_params(m.parameters, M, n, B, dtype), arr, arr, arr)

    def decide(p, v, w, Delta):
        state = m.initial(p, (M, B), dtype)
        step = Step(v, w, w - v, threshold(p, v, Delta), Delta, jnp.int32(0), 1e-3)
        return state, step, m.fires(p, state, step)

    def first(*args):
        state, _, out = decide(*args)
        return state, out

    state, out = _evaluate(first, fail, "fires", *args)
    if not isinstance(out, tuple) or len(out) != 2:
        fail(f"fires returned {_describe(out)}; expected a pair (mask, state)")
    mask = out[0]
    if not hasattr(mask, "shape") or tuple(mask.shape) != (M, B) or mask.dtype != jnp.bool_:
        fail(
            f"fires returned as its mask {_describe(mask)}; expected a bool array of shape "
            f"(M, B) = ({M}, {B}) (one decision per agent and run, e.g. |sigma| >= level)"
        )

    def second(p, v, w, Delta):
        _, step, (mask, pending) = decide(p, v, w, Delta)
        held = jnp.where(mask, w, v)
        return m.advance(p, pending, mask, step, held, w - held, mask)

    new_state = _evaluate(second, fail, "advance", *args)
    if _signature(new_state) != _signature(state):
        fail(
            f"advance returned {_describe(new_state)}; expected the structure, shapes and "
            f"dtypes initial gave: {_describe(state)}"
        )


def check_plant(plant: Any, fail, shape: dict[str, int] | None = None) -> None:
    """Evaluate ``plant.nonlinearity`` abstractly: ``n`` terms, each ``(M, B)`` of the state's
    dtype (or a scalar or array that broadcasts to it without growing it)."""
    if shape is None and not _AT_LOAD[0]:
        return
    import jax
    import jax.numpy as jnp

    M, B = (shape or SHAPE)["M"], (shape or SHAPE)["B"]
    states = plant.states
    n = (shape or SHAPE)["n"] if states is None else states[0]
    arr = jax.ShapeDtypeStruct((M, B), jnp.float32)
    out = _evaluate(lambda *iota: plant.nonlinearity(list(iota)), fail, "nonlinearity", *[arr] * n)
    if not isinstance(out, list | tuple) or len(out) != n:
        fail(f"nonlinearity returned {_describe(out)}; expected a list of n = {n} terms")
    for k, term in enumerate(out, start=1):
        if not hasattr(term, "shape") or tuple(term.shape) not in ((M, B), ()):
            fail(
                f"nonlinearity term f_{k} is {_describe(term)}; expected an array of shape "
                f"(M, B) = ({M}, {B}) like the states it receives (or a scalar)"
            )
        if not jnp.issubdtype(term.dtype, jnp.floating):
            fail(f"nonlinearity term f_{k} has dtype {term.dtype}; expected a float array")


_checked: set[tuple] = set()


def check_shapes(scenario: Any, batch: int) -> None:
    """The same checks with a run's real shapes (its M and n, ``batch`` runs), for the plug-in
    mechanisms registered now and the scenario's plant if a plug-in's; on the host before the
    run compiles, once per shape. The shipped ones are not evaluated."""
    from masctl import mechanisms, plants
    from masctl.mechanisms import ProtocolError

    shape = {"M": scenario.n_agents, "n": scenario.n_states, "B": max(int(batch), 1)}
    shipped = mechanisms.REGISTRY.builtins()
    todo: list[tuple[str, Any, Any]] = [
        ("mechanism", m, check_mechanism) for m in mechanisms.registered() if m.name not in shipped
    ]
    if scenario.plant not in plants.REGISTRY.builtins():
        todo.append(("plant", plants.get(scenario.plant), check_plant))
    for kind, obj, check in todo:
        key = (kind, id(obj), *shape.values())
        if key in _checked:
            continue

        def fail(text: str, kind: str = kind, obj: Any = obj) -> None:
            raise ProtocolError(f"{kind} {obj.name!r} with M = {shape['M']}, n = "
                                f"{shape['n']}, {shape['B']} runs: {text}")  # fmt: skip

        check(obj, fail, shape)
        _checked.add(key)


def _signature(tree: Any) -> Any:
    import jax

    leaves, structure = jax.tree_util.tree_flatten(tree)
    return structure, [(tuple(x.shape), np.dtype(x.dtype)) for x in leaves]


def _evaluate(fn, fail, what: str, *args: Any) -> Any:
    """`jax.eval_shape` of ``fn``; a plug-in's exception becomes ``fail``'s one line."""
    import jax

    try:
        return jax.eval_shape(fn, *args)
    except ConfigError:
        raise
    except (Exception, SystemExit, KeyboardInterrupt) as err:
        text = str(err).strip().splitlines()[0] if str(err).strip() else ""
        fail(f"evaluating {what} abstractly raised {type(err).__name__}: {text}"[:400])


__all__ = ["SHAPE", "check_mechanism", "check_plant", "check_shapes"]
