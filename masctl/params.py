"""Traced parameters: every number a user may sweep, and the one place that owns their forms.

At the boundary (CLI ``--set``, sweep and tuning files, `masctl.simulate_batch`) a parameter set
is a flat ``dict[str, array]`` of canonical names; each leaf is a scalar (shared by all agents)
or a per-agent vector of length M, and per-state gains have one name per state (``c1``, ``c2``,
..., ``cn``). For a batch every leaf is broadcast to ``(B, M)`` (`expand_params`). Inside the
compiled loop the same numbers travel as one typed `masctl.model.loop_params.LoopParams` (per-state
gains as tuples over k, every array batch-last). `PARAMETERS` is the registry (symbol, equation,
default, domain) that drives validation, help text and docs/model.md's parameter table. This
module imports no JAX (`masctl.lazy`), so reading a sweep file or a results folder starts none.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from masctl.base.config import DECIMAL, shown_value
from masctl.base.errors import MasctlError
from masctl.base.registry import MAX_NAME, Live


class ParameterError(MasctlError, ValueError):
    """A parameter name or value that the simulator does not accept."""


@dataclass(frozen=True)
class ParamSpec:
    """One traced parameter: paper symbol, equation, domain and the paper's value.

    ``per_state`` parameters exist once per state k (name + k); ``default`` is then a tuple
    indexed by k (the last entry repeats for larger n). ``per_agent_default``: ``default`` is a
    tuple indexed by agent instead (the last entry repeats for the remaining agents). ``domain``
    is one of ``positive``, ``nonnegative``, ``nonnegative_or_inf``, ``positive_or_inf``,
    ``unit_open`` (0 < x < 1), ``nonzero``, ``flag`` (0 or 1), ``real``, ``mechanism`` (a code
    of the mechanism registry, `masctl.mechanisms`).
    """

    name: str
    symbol: str
    equation: str
    description: str
    default: Any
    domain: str = "positive"
    per_state: bool = False
    paper: bool = True
    per_agent_default: bool = False


# fmt: off
#: The parameters of the plant, the faults and the controller; the trigger mechanisms' follow
#: them in `PARAMETERS` (`masctl.mechanisms.parameters`).
CORE_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("c", "c_k", "(15), (17)", "backstepping / compensation gain of state k",
              (15.0, 20.0), per_state=True),
    ParamSpec("nu", "ν_k", "(9)", "disturbance-observer gain of state k", (15.0, 15.0),
              per_state=True),
    ParamSpec("filter_a1", "a₁", "(14)", "command-filter bandwidth", 100.0),
    ParamSpec("filter_a2", "a₂", "(14)", "command-filter damping", 1.0),
    ParamSpec("rho_bar", "ρ̄", "(11)", "smoothing constant of the tanh control law", 0.05),
    ParamSpec("h", "h_k", "(18)", "leakage (σ-modification) of the RBF weights of state k",
              (5.0, 8.0), per_state=True),
    ParamSpec("h_phi", "h_ϕ", "(19)", "leakage of the sensor-bias estimate ϕ̂", 12.0),
    ParamSpec("h_r", "h_r", "(20)", "leakage of the estimate r̂", 4.0),
    ParamSpec("gamma_theta", "γ_θ,k", "(18)", "adaptation rate of the RBF weights of state k",
              (0.15, 0.08), per_state=True),
    ParamSpec("gamma_phi", "γ_ϕ", "(19)",
              "adaptation rate of ϕ̂ [choice: not given in the paper]", 0.15, paper=False),
    ParamSpec("gamma_r", "γ_r", "(20)", "adaptation rate of r̂", 0.008),
    ParamSpec("varpi1", "ϖ̄₁", "(10), (11)", "trigger offset in the relative mode (|v| < H)", 0.08),
    ParamSpec("varpi2", "ϖ̄₂", "(10), (11)", "fixed trigger threshold (|v| >= H)", 0.15),
    ParamSpec("H", "H", "(10)", "switching level: 0 = fixed (FT), inf = relative (RT)", 0.6,
              domain="nonnegative_or_inf"),
    ParamSpec("g", "g", "(10)", "decay rate of the dynamic threshold Δ", 0.005,
              domain="nonnegative"),
    ParamSpec("Delta0", "Δ₀", "(10), (11)", "initial dynamic threshold, in (0, 1)", 0.5,
              domain="unit_open"),
    ParamSpec("Gamma_bar", "Γ̄_i", "(15), (17)",
              "known sensor-gain bound per agent [choice: read as a known constant]",
              (0.34, 1.0), domain="nonzero", per_agent_default=True),
    ParamSpec("eta_bar", "η̄", "(11)",
              "known lower bound of actuator efficiency [choice: known constant]", 0.5),
    ParamSpec("observer", "—", "(9)", "disturbance observer on (1) or off (0, D̂ ≡ 0)", 1.0,
              domain="flag", paper=False),
    ParamSpec("sensor_gain", "Γ_i", "§4", "sensor gain after the sensor-fault onset", 1.0,
              domain="real", paper=False),
    ParamSpec("sensor_bias", "ϕ_i", "§4", "sensor-bias amplitude after onset (× sin t)", 0.0,
              domain="real", paper=False),
    ParamSpec("actuator_efficiency", "η_i", "§4", "actuator efficiency after the fault onset",
              1.0, domain="real", paper=False),
    ParamSpec("actuator_bias", "ϖ_i", "§4", "actuator-bias amplitude after onset (× sin t)",
              0.0, domain="real", paper=False),
)
# fmt: on

_CORE = {spec.name: spec for spec in CORE_PARAMETERS}


def core_spec(name: str) -> ParamSpec:
    """The entry of a core (non-trigger) parameter."""
    return _CORE[name]


_cache: dict[str, Any] = {"key": None}


def _registry() -> tuple[tuple[ParamSpec, ...], dict[str, ParamSpec]]:
    """`CORE_PARAMETERS` followed by the registered mechanisms' parameters, and the same by
    name (rebuilt when a mechanism is registered)."""
    from masctl import mechanisms

    key = mechanisms.registered()
    if _cache["key"] != key:
        specs = CORE_PARAMETERS + mechanisms.parameters()
        _cache.update(key=key, specs=specs, by_name={spec.name: spec for spec in specs})
    return _cache["specs"], _cache["by_name"]


#: Every traced parameter: `CORE_PARAMETERS`, then ``mechanism`` and the mechanisms' own.
PARAMETERS: Sequence[ParamSpec] = Live(lambda: _registry()[0])

DOMAIN_TEXT = {
    "positive": "a finite number > 0",
    "nonnegative": "a finite number >= 0",
    "nonnegative_or_inf": "a number >= 0 or inf",
    "unit_open": "a number in the open interval (0, 1)",
    "nonzero": "a finite non-zero number",
    "flag": "0 or 1 (also true/false, on/off)",
    "real": "a finite number",
    "positive_or_inf": "a number > 0 or inf",
}


#: Names a plug-in's parameter may not take: the results table's own columns and categorical
#: axes (`masctl.files.results.results_header`, the sweep's ``trigger`` and ``observer``) and the
#: loop's extra field ``temperature``. Metric columns (``mae_1``, ...) are refused by pattern.
RESERVED = ("run", "point", "seed", "diverged", "trigger", "observer", "temperature")
#: The methods of the loop's `masctl.model.loop_params.LoopParams`, which an attribute would not
#: reach.
LOOP_ATTRIBUTES = ("tree_flatten", "tree_unflatten")


def check_new_spec(spec: ParamSpec) -> str | None:
    """Why a plug-in's parameter ``spec`` is refused (None: accepted): a name that equals or
    expands to an existing name (``c1`` of the per-state ``c``, a results column such as
    ``seed`` or ``mae_1``), a domain not in `DOMAIN_TEXT`, or a default outside its domain."""
    from masctl.model.metrics import METRIC_NAMES

    name = spec.name
    if not isinstance(name, str) or not name.isidentifier() or name.startswith("_"):
        return "the name must be a Python identifier not starting with _"
    if len(name) > MAX_NAME or name in LOOP_ATTRIBUTES:
        return f"the name is reserved or longer than {MAX_NAME} characters"
    by_name = _registry()[1]
    if name in by_name:
        return "the name is already registered"
    base = name.rstrip("0123456789")
    if base != name and base in by_name and by_name[base].per_state:
        return f"the name is the per-state parameter {base!r} of state {name[len(base) :]}"
    columns = (*RESERVED, *METRIC_NAMES)
    if name in columns or (base.endswith("_") and base[:-1] in METRIC_NAMES and base != name):
        return "the name is a column of the results table (run, point, seed, mae_1, ...)"
    if spec.per_state or spec.per_agent_default:
        return "a mechanism's parameters are one value per agent"
    if spec.domain not in DOMAIN_TEXT:
        return f"domain {spec.domain!r} is unknown; allowed: {', '.join(DOMAIN_TEXT)}"
    default = spec.default
    if isinstance(default, bool) or not isinstance(default, int | float):
        return f"default {default!r} is not a number"
    if not in_domain(np.asarray(float(default)), spec.domain):
        return f"default {default!r} is not {domain_text(spec.domain)} (its domain {spec.domain})"
    return None


def domain_text(domain: str) -> str:
    """What a domain admits, in words."""
    if domain == "mechanism":
        from masctl import mechanisms

        return mechanisms.domain_text()
    return DOMAIN_TEXT[domain]


def parameter_names(n_states: int) -> tuple[str, ...]:
    """Canonical flat names for a scenario with ``n_states`` states (``c1 .. cn`` etc.)."""
    _check_count("n_states", n_states)
    names: list[str] = []
    for spec in PARAMETERS:
        if spec.per_state:
            names.extend(f"{spec.name}{k}" for k in range(1, n_states + 1))
        else:
            names.append(spec.name)
    return tuple(names)


def spec_of(name: str, n_states: int) -> ParamSpec:
    """The `ParamSpec` behind a canonical flat name, or a `ParameterError` with a suggestion."""
    if not isinstance(name, str):
        raise ParameterError(f"parameter name {name!r}: allowed: text (a parameter's name)")
    by_name = _registry()[1]
    if name in by_name and not by_name[name].per_state:
        return by_name[name]
    base, digits = name.rstrip("0123456789"), name[len(name.rstrip("0123456789")) :]
    if digits and base in by_name and by_name[base].per_state:
        if 1 <= int(digits) <= n_states:
            return by_name[base]
    valid = parameter_names(n_states)
    close = difflib.get_close_matches(name, valid, n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    raise ParameterError(f"unknown parameter {name!r}.{hint} Valid names: {', '.join(valid)}")


def _default_value(spec: ParamSpec, name: str, n_agents: int) -> np.ndarray:
    values = spec.default
    if spec.per_state:
        k = int(name[len(spec.name) :])
        return np.asarray(values[min(k, len(values)) - 1], dtype=np.float64)
    if spec.per_agent_default:
        return np.asarray([values[min(i, len(values) - 1)] for i in range(n_agents)], np.float64)
    return np.asarray(values, dtype=np.float64)


def _check_count(label: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ParameterError(f"{label} = {shown_value(value)}: allowed: an integer >= 1")


def default_params(n_agents: int, n_states: int) -> dict[str, np.ndarray]:
    """The paper's gains (docs/model.md §5) for every canonical name; fault magnitudes neutral."""
    _check_count("n_agents", n_agents)
    return {
        name: _default_value(spec_of(name, n_states), name, n_agents)
        for name in parameter_names(n_states)
    }


#: The non-decimal numbers ``--set`` reads (``inf`` is a valid threshold; ``nan`` is refused by
#: the domains, naming the parameter).
_SPECIAL = ("inf", "infinity", "nan")


def parse_value(name: str, text: str) -> np.ndarray:
    """Parse ``--set`` text: a number, ``inf``, a flag word, or comma-separated per-agent values."""
    words = {"true": 1.0, "on": 1.0, "yes": 1.0, "false": 0.0, "off": 0.0, "no": 0.0}
    if name == "mechanism":  # names (any case); a plug-in's load-order code is refused
        from masctl import mechanisms

        parts = [part.strip() for part in str(text).split(",")]
        codes = [mechanisms.codes(_number_or_text(part)) for part in parts]
        return np.asarray(codes[0] if len(codes) == 1 else codes, dtype=np.float64)
    out = []
    for part in str(text).split(","):
        part = part.strip()
        if part.lower() in words:
            out.append(words[part.lower()])
            continue
        try:
            if not (DECIMAL.fullmatch(part) or part.lower().lstrip("+-") in _SPECIAL):
                raise ValueError(part)
            out.append(float(part))
        except ValueError:
            raise ParameterError(
                f"parameter {name!r}: cannot read {part!r} as a number "
                f"(give a number, inf, or comma-separated per-agent numbers)"
            ) from None
    return np.asarray(out[0] if len(out) == 1 else out, dtype=np.float64)


def _number_or_text(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


def check_value(name: str, value: Any, n_agents: int, n_states: int) -> np.ndarray:
    """Validate one value against its domain and shape; returns it as a float64 array."""
    spec = spec_of(name, n_states)
    if isinstance(value, bool):
        value = float(value)
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"parameter {name!r}: {shown_value(value)} is not a number") from None
    if arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] != n_agents):
        raise ParameterError(
            f"parameter {name!r}: got shape {arr.shape}; allowed: a scalar or one value per "
            f"agent ({n_agents} values)"
        )
    if not in_domain(arr, spec.domain):
        shown = value if arr.ndim == 0 else shown_value(arr.tolist(), 100)
        raise ParameterError(
            f"parameter {name!r} = {shown}: allowed values are {domain_text(spec.domain)}"
        )
    return arr


def in_domain(arr: np.ndarray, domain: str) -> bool:
    """Whether every entry of ``arr`` lies in the named domain (see `ParamSpec`)."""
    if np.isnan(arr).any():
        return False
    finite = bool(np.isfinite(arr).all())
    checks = {
        "positive": lambda: finite and bool((arr > 0).all()),
        "nonnegative": lambda: finite and bool((arr >= 0).all()),
        "nonnegative_or_inf": lambda: bool((arr >= 0).all()),
        "unit_open": lambda: finite and bool(((arr > 0) & (arr < 1)).all()),
        "nonzero": lambda: finite and bool((arr != 0).all()),
        "flag": lambda: bool(np.isin(arr, (0.0, 1.0)).all()),
        "real": lambda: finite,
        "positive_or_inf": lambda: bool((arr > 0).all()),
        "mechanism": lambda: bool(np.isin(arr, np.arange(_mechanism_count())).all()),
    }
    return checks[domain]()


def validate_params(
    params: Mapping[str, Any],
    n_agents: int,
    n_states: int,
    defaults: Mapping[str, Any] | None = None,
    values: bool = True,
) -> dict[str, Any]:
    """Check shared parameters as `with_overrides` checks overrides: unknown names (with a
    did-you-mean), and with ``values`` each value's number, domain (non-finite values
    included) and shape. Missing names are filled from ``defaults``, or named when there are
    none. Returns the parameters (the given values unchanged)."""
    if not isinstance(params, Mapping):
        raise ParameterError(
            f"params: {type(params).__name__}; allowed: a mapping of names to values"
        )
    for name, value in params.items():
        if not isinstance(name, str):
            raise ParameterError(f"params: key {name!r}; allowed: parameter names (strings)")
        spec_of(name, n_states)
        if values:
            check_value(name, value, n_agents, n_states)
    missing = [name for name in parameter_names(n_states) if name not in params]
    if missing and defaults is None:
        raise ParameterError(
            f"params: missing {', '.join(missing)}; give every parameter (start from "
            f"scenario.default_params())"
        )
    return {**{name: defaults[name] for name in missing if defaults is not None}, **params}


def with_overrides(
    params: Mapping[str, Any], overrides: Mapping[str, Any], n_agents: int, n_states: int
) -> dict[str, np.ndarray]:
    """A copy of ``params`` with validated ``overrides`` (values or ``--set`` strings)."""
    for label, given in (("params", params), ("overrides", overrides)):
        if not isinstance(given, Mapping):
            raise ParameterError(
                f"{label}: {type(given).__name__}; allowed: a mapping of names to values"
            )
    out = dict(params)
    for name, value in overrides.items():
        if isinstance(value, str):
            value = parse_value(name, value)
        out[name] = check_value(name, value, n_agents, n_states)
    return out


def _mechanism_count() -> int:
    from masctl import mechanisms

    return len(mechanisms.registered())


# --- the parameter set inside the compiled loop: `masctl.model.loop_params` (a JAX pytree) --------


class Shape(Protocol):
    """What the parameter set needs to know of a scenario (`masctl.Scenario` has both)."""

    @property
    def n_agents(self) -> int: ...

    @property
    def n_states(self) -> int: ...


def expand_params(
    scenario: Shape,
    params: Mapping[str, Any],
    batch: int,
    dtype,
    batched: Mapping[str, Any] | None = None,
    xp: Any = None,
) -> dict:
    """Broadcast every leaf to ``(batch, M)``: shared leaves are scalars or ``(M,)``, leaves in
    ``batched`` have a leading batch axis: ``(batch,)`` or ``(batch, M)``.

    ``xp=numpy`` builds host arrays (no eager JAX ops to compile for each new batch size);
    the default, ``jax.numpy``, works on traced values too."""
    if xp is None:
        import jax.numpy as xp
    out = {}
    batched = dict(batched or {})
    n_agents = scenario.n_agents
    for name in parameter_names(scenario.n_states):
        if name in batched:
            value = xp.asarray(batched[name], dtype)
            value = value[:, None] if value.ndim == 1 else value
        else:
            value = xp.asarray(params[name], dtype)
        out[name] = xp.broadcast_to(value, (batch, n_agents))
    return out


def validate_batched(
    scenario: Shape, batched: Mapping[str, Any]
) -> tuple[dict[str, np.ndarray], int]:
    """Check names, shapes and domains of batched leaves; returns them and the batch size."""
    M, n = scenario.n_agents, scenario.n_states
    if not isinstance(batched, Mapping):
        raise ParameterError(
            f"batched: {type(batched).__name__}; allowed: a mapping of names to arrays of shape "
            f"(batch,) or (batch, {M}), e.g. {{'c1': [10.0, 20.0]}}"
        )
    out, size = {}, None
    for name, value in batched.items():
        spec_of(name, n)
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ParameterError(
                f"batched parameter {name!r}: not an array of numbers; allowed: shape (batch,) "
                f"or (batch, {M})"
            ) from None
        if arr.ndim not in (1, 2) or (arr.ndim == 2 and arr.shape[1] != M):
            raise ParameterError(
                f"batched parameter {name!r}: shape {arr.shape}; allowed: (batch,) or (batch, {M})"
            )
        if size is not None and arr.shape[0] != size:
            raise ParameterError(
                f"batched parameter {name!r}: batch size {arr.shape[0]} != {size} of the others"
            )
        size = arr.shape[0]
        if size == 0:
            raise ParameterError(
                f"batched parameter {name!r}: an empty batch (shape {arr.shape}); allowed: at "
                f"least one run, shape (batch,) or (batch, {M})"
            )
        spec = spec_of(name, n)
        if not in_domain(arr, spec.domain):  # one vectorised check; name the first bad run
            bad = next(i for i in range(size) if not in_domain(arr[i], spec.domain))
            check_value(name, arr[bad] if arr.ndim == 2 else arr[bad].item(), M, n)
        out[name] = arr
    return out, size or 0
