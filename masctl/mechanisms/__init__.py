"""The mechanism registry: every trigger mechanism masctl knows, in code order.

A mechanism's code (the value of the traced parameter ``mechanism``) is its position here. The
shipped ones are ``event`` (eq. 10, as FT / RT / ST by H), ``periodic``, ``dynamic`` and
``continuous``; plug-ins (`masctl.plugins`) append theirs with `register`. Everything that names
mechanisms is derived from this list: the trigger names of ``--trigger`` and of sweep ``trigger``
axes, their help, the parameter registry's trigger parameters, the step-dependent checks, the
relaxed form's refusal, labels and docs/model.md's mechanism table (tests/test_registries.py).
"""

from __future__ import annotations

import difflib
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from masctl.base.registry import MAX_NAME, ProtocolError, Registry, check_entry
from masctl.mechanisms.base import Alias, Mechanism, Relaxed, Step, threshold
from masctl.mechanisms.continuous import CONTINUOUS
from masctl.mechanisms.dynamic import DYNAMIC
from masctl.mechanisms.event import EVENT
from masctl.mechanisms.periodic import PERIODIC
from masctl.params import ParameterError, ParamSpec


def _changed() -> None:
    jax = sys.modules.get("jax")  # nothing was compiled before JAX was imported
    if jax is not None:
        jax.clear_caches()  # a compiled step selects among the mechanisms registered when traced


#: The mechanisms in code order: a mechanism's code is its position, plug-ins append.
REGISTRY: Registry[Mechanism] = Registry(
    "mechanism",
    [(m.name, m) for m in (EVENT, PERIODIC, DYNAMIC, CONTINUOUS)],
    check=lambda m, source: check_protocol(m, source),
    error=ParameterError,
    ordered=True,
    on_change=_changed,
)


def registered() -> tuple[Mechanism, ...]:
    """Every registered mechanism; a mechanism's code is its index."""
    return REGISTRY.entries()


def names() -> tuple[str, ...]:
    """The mechanisms' names, in code order."""
    return REGISTRY.names()


def code_of(name: str) -> int:
    """The code of the mechanism ``name``."""
    return REGISTRY.code_of(name)


def triggers() -> dict[str, int]:
    """Every trigger name (the mechanisms' aliases, in code order) and its mechanism's code."""
    return {alias.name: code for code, m in enumerate(registered()) for alias in m.names()}


def alias(name: str) -> Alias:
    """The `Alias` of a canonical trigger name."""
    for m in registered():
        for a in m.names():
            if a.name == name:
                return a
    raise KeyError(name)


def trigger_name(name: str) -> str:
    """The canonical spelling of a trigger name (case-insensitive), or a `ParameterError` that
    suggests the closest one."""
    known = triggers()
    canonical = {key.lower(): key for key in known}
    key = str(name).lower()
    if key in canonical:
        return canonical[key]
    close = difflib.get_close_matches(key, list(canonical), n=1, cutoff=0.5)
    hint = f" Did you mean {canonical[close[0]]!r}?" if close else ""
    allowed = ", ".join(repr(key) for key in known)
    raise ParameterError(f"trigger {name!r}: unknown.{hint} Allowed: {allowed}")


def codes(value: Any) -> Any:
    """A file's value of ``mechanism`` with mechanism names (any case) as their codes: a name
    or a list of them and numbers. A number that is a plug-in's code is refused: plug-in codes
    follow the load order, so files name them."""

    def one(item: Any) -> Any:
        if isinstance(item, str):
            lookup = {name.lower(): code for code, name in enumerate(names())}
            if item.lower() not in lookup:
                raise ParameterError(REGISTRY.unknown(item, "parameter 'mechanism':"))
            return float(lookup[item.lower()])
        shipped = len(REGISTRY.builtins())
        if isinstance(item, int | float) and not isinstance(item, bool) and item >= shipped:
            if float(item) in range(len(names())):
                raise ParameterError(
                    f"parameter 'mechanism' = {item!r}: a plug-in mechanism's code depends on "
                    f"the load order; give its name ({names()[int(item)]!r})"
                )
        return item

    return [one(item) for item in value] if isinstance(value, list) else one(value)


def trigger_overrides(name: str) -> dict[str, float]:
    """The parameters a named trigger sets for one run (``--trigger``): ``mechanism`` and its
    alias's fixed and default values (FT, RT, ST: H = 0, inf, ST's level)."""
    name = trigger_name(name)
    a = alias(name)
    return {"mechanism": float(triggers()[name]), **a.fixed, **a.default}


def fixed_parameters() -> tuple[str, ...]:
    """The parameters some trigger name pins (FT's and RT's ``H``): what `trigger_label`
    reads besides the code."""
    out: list[str] = []
    for m in registered():
        for a in m.names():
            out += [name for name in a.fixed if name not in out]
    return tuple(out)


def trigger_label(code: float, values: Mapping[str, Any]) -> str:
    """The trigger name of a run from its ``mechanism`` code and its parameters (those of
    `fixed_parameters`): the first alias of the mechanism whose fixed values the run has (an
    alias with none matches)."""
    m = registered()[int(code)]
    for a in m.names():
        if all(k in values and float(values[k]) == v for k, v in a.fixed.items()):
            return a.name
    return m.name


def trigger_color(name: str) -> str:
    """The figure colour of the trigger name ``name`` ("" for none, or a name not registered)."""
    try:
        return alias(name).color
    except KeyError:
        return ""


def trigger_help() -> str:
    """The trigger names with what each sets, for ``--trigger``'s help."""
    items = [f"{a.name} ({a.help})" if a.help else a.name for m in registered() for a in m.names()]
    return ", ".join(items[:-1]) + " or " + items[-1] if len(items) > 1 else items[0]


def fixed_levels(parameter: str) -> dict[str, float]:
    """The trigger names whose alias sets ``parameter`` and its value (FT / RT / ST by H)."""
    out = {}
    for m in registered():
        for a in m.names():
            both = {**a.fixed, **a.default}
            if parameter in both:
                out[a.name] = both[parameter]
    return out


def mechanism_spec() -> ParamSpec:
    """The registry entry of the traced parameter ``mechanism``."""
    codes = ", ".join(
        f"{code} {m.name}"
        + (f" ({' / '.join(a.name for a in m.aliases)} by H)" if m.aliases else "")
        for code, m in enumerate(registered())
    )
    return ParamSpec(
        "mechanism",
        "—",
        "§4",
        f"trigger mechanism: {codes} (set by --trigger or the sweep axis trigger)",
        0.0,
        domain="mechanism",
        paper=False,
    )


def parameters() -> tuple[ParamSpec, ...]:
    """``mechanism`` and every mechanism's own parameters, in code order."""
    return (mechanism_spec(),) + tuple(spec for m in registered() for spec in m.parameters)


def domain_text() -> str:
    """What the parameter ``mechanism`` accepts."""
    codes = ", ".join(f"{code} ({name})" for code, name in enumerate(names()))
    return codes + " (or give the name; --trigger and the sweep axis trigger set it)"


def timing_parameters() -> tuple[str, ...]:
    """``mechanism`` and the parameters the mechanisms' step-dependent checks read."""
    out = ["mechanism"]
    for m in registered():
        out += [name for name in m.timing_parameters if name not in out]
    return tuple(out)


def discrete_parameters() -> tuple[str, ...]:
    """``mechanism`` and the mechanisms' parameters whose values are codes or whole steps (grid
    axes only, never random or tuned ones)."""
    return ("mechanism",) + tuple(name for m in registered() for name in m.discrete)


#: `discrete_parameters`, live.
DISCRETE: Sequence[str] = REGISTRY.live(discrete_parameters)
#: `timing_parameters`, live.
TIMING_PARAMETERS: Sequence[str] = REGISTRY.live(timing_parameters)
#: `triggers`, live: every trigger name and its mechanism's code.
TRIGGERS: Mapping[str, int] = REGISTRY.live(triggers)  # type: ignore[assignment]


def relaxable() -> tuple[int, ...]:
    """The codes of the mechanisms with a relaxed form."""
    return tuple(code for code, m in enumerate(registered()) if m.relaxed is not None)


def unrelaxed_parameters() -> tuple[str, ...]:
    """``mechanism`` and the parameters of the mechanisms without a relaxed form, which the
    relaxed loop never reads."""
    return ("mechanism",) + tuple(
        spec.name for m in registered() if m.relaxed is None for spec in m.parameters
    )


def check_timing(
    dt: float,
    params: Mapping[str, Any],
    batched: Mapping[str, Any] | None = None,
    rows: str = "run",
    first_row: int = 0,
) -> None:
    """Each mechanism's checks that need the step ``dt``, for the runs that use it (a periodic
    run's whole-step period, a dynamic run's bound on θ_d). ``params`` are shared values
    (scalars or ``(M,)``), ``batched`` per-run ``(B,)`` or ``(B, M)``; an error names the
    parameter, the value, dt and, for batched values, the ``rows`` index (from ``first_row``)."""
    batched = batched or {}
    names_ = timing_parameters()
    values = {}
    for name in names_:
        if name in batched:
            value = np.asarray(batched[name], np.float64)
            values[name] = value[:, None] if value.ndim == 1 else value
        else:
            value = np.asarray(params[name], np.float64)
            values[name] = value[None] if value.ndim == 1 else value
    shape = np.broadcast_shapes(*(v.shape for v in values.values()))
    values = {name: np.broadcast_to(value, shape) for name, value in values.items()}

    def at(mask: np.ndarray) -> tuple[int, str]:
        index = int(np.flatnonzero(mask)[0])
        row = np.unravel_index(index, shape)[0] if len(shape) == 2 else 0
        batch = any(n in batched for n in names_) and len(shape) == 2
        return index, f" ({rows} {first_row + int(row)})" if batch else ""

    code = values["mechanism"]
    for c, m in enumerate(registered()):
        m.check(dt, values, code == c, at)


# --- registration ------------------------------------------------------------------------------


def _overrides(m: Mechanism, method: str) -> bool:
    return getattr(type(m), method, None) is not getattr(Mechanism, method)


def check_protocol(m: Any, source: str = "") -> None:
    """Refuse, naming what is missing, an object that is not a usable mechanism: its metadata
    (name, label, aliases, parameters: `masctl.params.check_new_spec`), then its arrays by
    abstract evaluation (`masctl.mechanisms.shapes.check_mechanism`), in the registry's one
    check (`masctl.base.registry.check_entry`)."""
    from masctl.mechanisms.shapes import check_mechanism

    check_entry("mechanism", m, source, _check_metadata, check_mechanism)


def _check_metadata(m: Any, fail: Callable[[str], None]) -> None:
    if not isinstance(m, Mechanism):
        fail("not a masctl.mechanisms.Mechanism (subclass it and set name, label, fires)")
    REGISTRY.check_new_name(m.name, fail, "my_trig")
    if not isinstance(m.label, str) or not m.label:
        fail("missing 'label' (a short description for tables and help)")
    if not _overrides(m, "fires"):
        fail("missing 'fires(self, p, state, step) -> (mask, state)'")
    from masctl.params import PARAMETERS, check_new_spec

    specs = m.parameters
    if not isinstance(specs, tuple | list):
        fail(f"'parameters' is {type(specs).__name__}; expected a tuple of ParamSpec")
    ours: set[str] = set()
    for spec in specs:
        if not isinstance(spec, ParamSpec):
            fail(f"parameter {spec!r} is not a masctl.params.ParamSpec")
        if spec.name in ours:
            fail(f"parameter {spec.name!r} is given twice")
        if (why := check_new_spec(spec)) is not None:
            fail(f"parameter {spec.name!r}: {why}")
        ours.add(spec.name)
    known = {spec.name for spec in PARAMETERS} | ours
    taken = {key.lower() for key in triggers()}
    aliases = m.names()
    if not isinstance(aliases, tuple | list) or not aliases:
        fail("'aliases' must be a tuple of masctl.mechanisms.Alias objects")
    for a in aliases:
        if not isinstance(a, Alias) or not isinstance(a.name, str) or not a.name:
            fail("'aliases' must be masctl.mechanisms.Alias objects with a name")
        if len(a.name) > MAX_NAME:
            fail(f"trigger name of {len(a.name)} characters; allowed: at most {MAX_NAME}")
        if a.name.lower() in taken:
            fail(f"the trigger name {a.name!r} is already registered")
        taken.add(a.name.lower())
        for key, value in {**a.fixed, **a.default}.items():
            if key not in known:
                fail(f"trigger name {a.name!r} sets {key!r}, which is not a parameter")
            if isinstance(value, bool) or not isinstance(value, int | float):
                fail(f"trigger name {a.name!r} sets {key!r} = {value!r}; expected a number")
    for attr in ("timing_parameters", "discrete"):
        for name in getattr(m, attr):
            if name not in known:
                fail(f"{attr.replace('_', ' ')} parameter {name!r} is not a registered parameter")
    if m.relaxed is not None and not isinstance(m.relaxed, Relaxed):
        fail("'relaxed' must be None or a masctl.mechanisms.Relaxed")


def register(m: Mechanism, source: str = "") -> Mechanism:
    """Append ``m`` to the registry (its code is the next one); returns it. Register before the
    first simulation: a program compiled earlier does not know it."""
    return REGISTRY.register(m, source)


def unregister(name: str) -> None:
    """Remove a plug-in's mechanism (the last ones only; tests)."""
    REGISTRY.unregister(name)


def table_markdown() -> str:
    """docs/model.md's mechanism table, from the registry."""
    lines = [
        "| code | mechanism | trigger names | parameters | relaxed form | |",
        "|---|---|---|---|---|---|",
    ]
    for code, m in enumerate(registered()):
        aliases = ", ".join(
            f"`{a.name}`" + (f" ({a.help})" if a.help and a.name != m.name else "")
            for a in m.names()
        )
        params = ", ".join(f"`{spec.name}`" for spec in m.parameters) or "—"
        relaxed = "yes" if m.relaxed is not None else "no"
        lines.append(f"| {code} | `{m.name}` | {aliases} | {params} | {relaxed} | {m.label} |")
    return "\n".join(lines)


__all__ = [
    "Alias",
    "Mechanism",
    "ProtocolError",
    "Relaxed",
    "Step",
    "threshold",
    "registered",
    "names",
    "code_of",
    "triggers",
    "trigger_name",
    "trigger_overrides",
    "trigger_label",
    "register",
    "unregister",
    "check_timing",
    "check_protocol",
]
