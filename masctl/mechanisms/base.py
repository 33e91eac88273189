"""The protocol of a trigger mechanism (docs/extending.md), and what one decision sees.

A mechanism is one object: its name and the trigger names (aliases) that select it, the traced
parameters it reads, its state in the scan carry, its decision, the host-side checks that need
the step dt, its relaxed form (or None) and its label. `masctl.mechanisms` keeps the registry;
`masctl.model.trigger` runs every registered mechanism's decision in one compiled step and selects
the run's by its ``mechanism`` code, so one program runs a batch that mixes them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from masctl.lazy import LazyModule, jnp
from masctl.params import ParameterError, ParamSpec

# The control law's module, imported on first use (it imports JAX).
backstepping: Any = LazyModule("masctl.model.controller.backstepping")


class Step(NamedTuple):
    """What a decision at the start of step ``s`` sees (arrays ``(M, B)``, batch last): the held
    input ``v``, the continuous law's ``w``, the mismatch ``sigma = w - v``, eq. (10)'s
    threshold ``level`` of the held ``v`` (`threshold`), the paper's dynamic threshold
    ``Delta``, the step index ``s`` (int32 scalar) and the step ``dt`` [s]."""

    v: Any
    w: Any
    sigma: Any
    level: Any
    Delta: Any
    s: Any
    dt: float


def threshold(p, v, Delta):
    """The right-hand side of eq. (10) for the held input ``v``: ``Δ|v| + ϖ̄₁`` in the relative
    mode (``|v| < H``, `masctl.model.controller.backstepping.relative_mode`), ``ϖ̄₂`` after."""
    return jnp.where(backstepping.relative_mode(p, v), Delta * jnp.abs(v) + p.varpi1, p.varpi2)


@dataclass(frozen=True)
class Alias:
    """A trigger name that selects a mechanism (``--trigger``, a sweep's ``trigger`` axis).

    ``fixed``: parameters the name pins wherever it is used (FT's H = 0); ``default``:
    parameters ``--trigger`` sets and a sweep point keeps its own value of (ST's H);
    ``color``: its points and front in figures (a matplotlib colour; empty: the next free
    colour of the figure)."""

    name: str
    fixed: Mapping[str, float] = field(default_factory=dict)
    default: Mapping[str, float] = field(default_factory=dict)
    help: str = ""
    color: str = ""


@dataclass(frozen=True)
class Relaxed:
    """The smooth form of a mechanism's decision, for gradients only (`masctl.model.relaxed`):
    ``decide(p, state, w) -> (trigger_state, fractional_fired, sigma_after)``."""

    decide: Callable[..., tuple]


class Mechanism:
    """Base class of a trigger mechanism; a subclass sets the class attributes and overrides
    `fires` (and `initial` / `advance` / `check` / `header` where it needs them).

    * ``name``: the mechanism's name (the ``mechanism`` parameter accepts it as a word);
    * ``aliases``: the trigger names that select it (default: its name only);
    * ``parameters``: the traced parameters it adds to the registry (`masctl.params`);
    * ``timing_parameters``: the parameters its `check` reads (values depend on dt);
    * ``discrete``: its parameters that take whole steps or codes (grid axes only);
    * ``label``: a short description for tables, figures and help;
    * ``color``: the colour of its points and fronts in figures, where it has no aliases;
    * ``relaxed``: its smooth form, or None (then ``masctl tune`` refuses it);
    * ``signals``: recordable signals of its state, name -> function of the state.
    """

    name: str = ""
    label: str = ""
    color: str = ""
    aliases: tuple[Alias, ...] = ()
    parameters: tuple[ParamSpec, ...] = ()
    timing_parameters: tuple[str, ...] = ()
    discrete: tuple[str, ...] = ()
    relaxed: Relaxed | None = None
    signals: Mapping[str, Callable[[Any], Any]] = {}

    def names(self) -> tuple[Alias, ...]:
        """The trigger names that select this mechanism."""
        return self.aliases or (Alias(self.name, help=self.label, color=self.color),)

    def initial(self, p, shape: tuple[int, ...], dtype) -> Any:
        """This mechanism's state in the scan carry at step 0 (a pytree; () for none)."""
        return ()

    def fires(self, p, state, step: Step) -> tuple[Any, Any]:
        """The decision: ``(mask, state)``, the mask where this mechanism would fire and its
        state as `advance` receives it."""
        raise NotImplementedError

    def advance(self, p, state, mask, step: Step, v, after, active) -> Any:
        """The state after the decision: ``mask`` is this mechanism's own mask, ``v`` the new
        held input, ``after = w - v``, ``active`` where the run uses this mechanism."""
        return state

    def check(self, dt: float, values: Mapping[str, np.ndarray], active: np.ndarray, at) -> None:
        """Host checks that need dt, for the entries in ``active``; ``values`` holds the
        `timing_parameters` broadcast to one shape, ``at(mask)`` gives the first bad entry's
        flat index and its row text for the error. Raise `ParameterError`."""

    def header(self, trigger: str, value: Callable[[str], float]) -> str:
        """``simulate``'s description of a run of trigger name ``trigger``; ``value(name)``
        reads a parameter of the run."""
        return trigger


def refuse(name: str, value: Any, at: str, text: str) -> None:
    """Raise the `ParameterError` a mechanism's `Mechanism.check` gives."""
    raise ParameterError(f"parameter {name!r} = {value}{at}: {text}")


__all__ = ["Alias", "Mechanism", "Relaxed", "Step", "threshold", "refuse"]
