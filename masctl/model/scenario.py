"""A simulation's scenario: shapes, schedules, topology, horizon (frozen, hashable).

Its shape (M, n, horizon, dt, integrator, plant, RBF layout, noise, leader and disturbance) is
the static argument of the compiled program; its structure (topology, fault onsets, initial
state) is traced data of the call (`masctl.model.structure`); every sweepable number lives in the
parameter pytree (`masctl.params`). A `Scenario` is a frozen dataclass of tuples, hashable.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from masctl import params as params_mod
from masctl.base.config import listed, shown_value
from masctl.base.errors import MasctlError
from masctl.base.jsonutil import json_list
from masctl.base.registry import Registry
from masctl.model.topology import (
    MAGNITUDE_LIMIT,
    MAX_AGENTS,
    TopologyMode,
    agent_count,
    paper_modes,
    switching_tables,
)

#: The most states per agent (n): the plant's order; M x n initial values are held on the host.
MAX_STATES = 100

#: The most RBF centres ς_j (each one a weight per agent and state in the compiled loop).
MAX_CENTERS = 1_000

#: The narrowest RBF width ζ: ζ² divides in Φ_j, and float32 keeps it well above 0.
MIN_RBF_WIDTH = 1e-3

#: The largest ``divergence_bound``: states are compared with it in float32, whose largest
#: number is about 3.4e38; a larger bound would be inf there and flag nothing but non-finite
#: states.
MAX_DIVERGENCE_BOUND = 1e30


class ScenarioError(MasctlError, ValueError):
    """A scenario field with a value the simulator does not accept."""


@dataclass(frozen=True)
class Sinusoid:
    """One term ``amplitude * sin(frequency * t + phase)`` of a signal (rad/s, rad)."""

    amplitude: float
    frequency: float
    phase: float = 0.0


_COS = math.pi / 2  # cos(x) = sin(x + pi/2)

#: The horizon of the paper's simulation (s), every scenario's default [choice: the paper does
#: not state it; docs/model.md §7].
PAPER_HORIZON = 30.0

#: Leader y_d(t) = 0.8 sin t + 0.2 sin 3t (docs/model.md §1); its derivative is taken analytically.
PAPER_LEADER = (Sinusoid(0.8, 1.0), Sinusoid(0.2, 3.0))

#: Deterministic part of d_{i,k}(t), per state (docs/model.md §1). For n > 2 states the pattern
#: repeats (odd states like d_1, even states like d_2).
PAPER_DISTURBANCE = (
    (Sinusoid(0.8, 2.0), Sinusoid(0.1, 5.0)),
    (Sinusoid(0.4, 1.2, _COS), Sinusoid(0.1, 4.0, _COS)),
)


def _check_agents(n_agents: Any) -> None:
    agent_count(n_agents, "n_agents", ScenarioError)


@dataclass(frozen=True)
class Faults:
    """Fault schedule (docs/model.md §1): onsets per agent (s, ``inf`` = never) and default
    magnitudes.

    Before its onset an agent's sensor is healthy (Γ = 1, ϕ = 0) and its actuator too (η = 1,
    ϖ = 0); strictly after it, Γ_i, ϕ_i(t) = bias·sin(ω t), η_i, ϖ_i(t) = bias·sin(ω t) take the
    magnitudes from the parameter pytree (``sensor_gain``, ``sensor_bias``,
    ``actuator_efficiency``, ``actuator_bias``); the values here are only their defaults.
    """

    sensor_onset: tuple[float, ...]
    actuator_onset: tuple[float, ...]
    sensor_gain: tuple[float, ...]
    sensor_bias: tuple[float, ...]
    actuator_efficiency: tuple[float, ...]
    actuator_bias: tuple[float, ...]
    bias_frequency: float = 1.0

    @classmethod
    def none(cls, n_agents: int) -> Faults:
        """No faults at all."""
        _check_agents(n_agents)
        inf = (math.inf,) * n_agents
        return cls(
            inf, inf, (1.0,) * n_agents, (0.0,) * n_agents, (1.0,) * n_agents, (0.0,) * n_agents
        )

    @classmethod
    def paper(cls, n_agents: int = 4) -> Faults:
        """Agent 1: Γ = 0.34, ϕ = 0.28 sin t after 15 s; all: η = 0.5, ϖ = 0.5 sin t after 10 s."""
        _check_agents(n_agents)
        rest = n_agents - 1
        return cls(
            sensor_onset=(15.0,) + (math.inf,) * rest,
            actuator_onset=(10.0,) * n_agents,
            sensor_gain=(0.34,) + (1.0,) * rest,
            sensor_bias=(0.28,) + (0.0,) * rest,
            actuator_efficiency=(0.5,) * n_agents,
            actuator_bias=(0.5,) * n_agents,
        )

    def moved(self, kind: str, agents: Sequence[int], onset: float | None = None) -> Faults:
        """These faults with the ``kind`` fault (``"sensor"`` or ``"actuator"``) on ``agents``
        (0-based) only: each takes the onset (or ``onset``), magnitude and bias of the first
        agent with a fault of that kind (the paper's when none has one); every other agent is
        healthy in that kind, and the other kind is unchanged."""
        if kind not in ("sensor", "actuator"):
            raise ScenarioError(f"kind = {shown_value(kind)}: allowed: 'sensor', 'actuator'")
        onsets = getattr(self, f"{kind}_onset")
        magnitude = "sensor_gain" if kind == "sensor" else "actuator_efficiency"
        names = (f"{kind}_onset", magnitude, f"{kind}_bias")
        first = next((i for i, t in enumerate(onsets) if math.isfinite(t)), None)
        origin, row = (self, first) if first is not None else (Faults.paper(1), 0)
        template = {name: getattr(origin, name)[row] for name in names}
        if onset is not None:
            template[names[0]] = float(onset)
        healthy, chosen = Faults.none(len(onsets)), set(agents)
        out: dict[str, Any] = {
            name: tuple(
                template[name] if i in chosen else getattr(healthy, name)[i]
                for i in range(len(onsets))
            )
            for name in names
        }
        return dataclasses.replace(self, **out)


@dataclass(frozen=True)
class Scenario:
    """The static part of a run. Fields marked [choice] are readings of the garbled paper."""

    topology: tuple[TopologyMode, ...]
    initial_state: tuple[tuple[float, ...], ...]
    faults: Faults
    horizon: float = PAPER_HORIZON
    dt: float = 1e-3
    integrator: str = "rk4"
    leader: tuple[Sinusoid, ...] = PAPER_LEADER
    disturbance: tuple[tuple[Sinusoid, ...], ...] = PAPER_DISTURBANCE
    #: Amplitude of the white noise ξ added to every d_{i,k} (docs/model.md §1); 0: no noise.
    noise_amplitude: float = 0.05
    #: RBF centres ς_j [choice: the symmetric grid -3..3; the text's centres are garbled].
    rbf_centers: tuple[float, ...] = (-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0)
    #: RBF width ζ in Φ_j(x) = exp(-‖x - ς_j‖² / ζ²).
    rbf_width: float = 2.0
    #: Initial RBF weights θ̂(0) [choice: the paper's [0.05, 0.05]ᵀ read as every weight].
    theta0: float = 0.05
    #: Initial estimates ϕ̂(0), r̂(0).
    phi_hat0: float = 0.1
    r_hat0: float = 0.1
    #: A run is flagged diverged when any state is non-finite or exceeds this (docs/model.md §5).
    divergence_bound: float = 1e6
    #: Steps per block of pre-drawn noise (performance only: the draws do not depend on it; the
    #: float32 error sums are folded per block, so metrics may move by an ulp).
    noise_block: int = 250
    #: The plant of `masctl.plants` (its nonlinearity f, docs/model.md §1.2).
    plant: str = "paper"
    name: str = field(default="custom", compare=False)

    @property
    def n_agents(self) -> int:
        return len(self.initial_state)

    @property
    def n_states(self) -> int:
        return len(self.initial_state[0])

    @property
    def n_steps(self) -> int:
        """N_s = T / dt step starts (rounded; the horizon must be a multiple of dt)."""
        return int(round(self.horizon / self.dt))

    def replace(self, **changes: Any) -> Scenario:
        """A validated copy with some fields changed (an unknown field is a `ScenarioError`)."""
        fields = [f.name for f in dataclasses.fields(Scenario)]
        unknown = [key for key in changes if key not in fields]
        if unknown:
            raise ScenarioError(
                f"{shown_value(unknown[0])}: not a field of Scenario; allowed: {', '.join(fields)}"
            )
        return dataclasses.replace(self, **changes).validated()

    def validated(self) -> Scenario:
        """Check every field; raise `ScenarioError` naming the field, value and what is allowed.

        Every number must be finite and of magnitude at most `MAGNITUDE_LIMIT` (times may be
        larger, fault onsets ``inf``), the initial state below ``divergence_bound``: the run
        then starts from numbers float32 holds, before any work."""
        self._check_types()
        M, n = self.n_agents, self.n_states
        if not 1 <= M <= MAX_AGENTS:
            raise ScenarioError(f"initial_state: {M:,} agents; allowed: 1 .. {MAX_AGENTS:,}")
        if not 2 <= n <= MAX_STATES or any(len(row) != n for row in self.initial_state):
            raise ScenarioError(
                f"initial_state: every agent needs the same n states, 2 <= n <= {MAX_STATES}, "
                f"got rows of {sorted({len(row) for row in self.initial_state})[:5]} states"
            )
        if not all(math.isfinite(x) for row in self.initial_state for x in row):
            raise ScenarioError(
                f"initial_state = {shown_value(self.initial_state)}: allowed: finite numbers (a "
                f"non-finite start diverges at step 0)"
            )
        for label, value in (("horizon", self.horizon), ("dt", self.dt)):
            if not (math.isfinite(value) and value > 0):
                raise ScenarioError(f"{label} = {value}: allowed values are finite numbers > 0")
        if self.dt > self.horizon:
            raise ScenarioError(f"dt = {self.dt} is larger than the horizon {self.horizon}")
        if not math.isfinite(self.horizon / self.dt):  # a denormal dt: steps past any count
            raise ScenarioError(
                f"dt = {self.dt:g}: the {self.horizon:g} s horizon has more steps than a number "
                f"holds; allowed: a step whose count fits the run's limit (--max-steps)"
            )
        if abs(self.n_steps * self.dt - self.horizon) > 1e-9 * max(1.0, self.horizon):
            raise ScenarioError(
                f"horizon = {self.horizon} is not a whole number of steps of dt = {self.dt}"
            )
        from masctl import plants

        if (refused := plants.check(self.plant, n)) is not None:
            raise ScenarioError(refused)
        from masctl.model.integrators import INTEGRATORS

        if self.integrator not in INTEGRATORS:
            raise ScenarioError(INTEGRATORS.unknown(self.integrator, "integrator ="))
        if not (self.noise_amplitude >= 0 and math.isfinite(self.noise_amplitude)):
            raise ScenarioError(
                f"noise_amplitude = {self.noise_amplitude}: allowed values are finite numbers >= 0"
            )
        if len(self.disturbance) < 1:
            raise ScenarioError("disturbance: give at least one state's terms")
        if not self.rbf_centers or not all(math.isfinite(c) for c in self.rbf_centers):
            raise ScenarioError(
                f"rbf_centers = {shown_value(self.rbf_centers)}: allowed: finite numbers, one or "
                f"more"
            )
        if len(self.rbf_centers) > MAX_CENTERS:
            raise ScenarioError(
                f"rbf_centers: {len(self.rbf_centers):,} centres; allowed: 1 .. {MAX_CENTERS:,}"
            )
        if not (math.isfinite(self.rbf_width) and self.rbf_width > 0):
            raise ScenarioError(f"rbf_width = {self.rbf_width}: allowed: a finite number > 0")
        if not MIN_RBF_WIDTH <= self.rbf_width <= MAGNITUDE_LIMIT:
            raise ScenarioError(
                f"rbf_width = {self.rbf_width}: allowed: {MIN_RBF_WIDTH:g} .. "
                f"{MAGNITUDE_LIMIT:g} (the width ζ of exp(-|x - ς|² / ζ²))"
            )
        if isinstance(self.noise_block, bool) or not isinstance(self.noise_block, int | np.integer):
            raise ScenarioError(
                f"noise_block = {shown_value(self.noise_block)}: allowed: an integer >= 1"
            )
        if self.noise_block < 1:
            raise ScenarioError(f"noise_block = {self.noise_block}: allowed: an integer >= 1")
        if not (math.isfinite(self.divergence_bound) and self.divergence_bound > 0):
            raise ScenarioError(
                f"divergence_bound = {self.divergence_bound}: allowed: a finite number > 0 (a run "
                f"is flagged diverged when a state exceeds it; 0 or less flags every run)"
            )
        if self.divergence_bound > MAX_DIVERGENCE_BOUND:
            raise ScenarioError(
                f"divergence_bound = {self.divergence_bound:g}: allowed: at most "
                f"{MAX_DIVERGENCE_BOUND:g} (states are compared with it in float32)"
            )
        self._check_magnitudes()
        try:
            tables = switching_tables(self.topology)
        except ValueError as err:
            raise ScenarioError(f"topology: {err}") from None
        if tables.parents.shape[1] != M:
            raise ScenarioError(
                f"topology has {tables.parents.shape[1]} agents but initial_state has {M}"
            )
        for label in (
            "sensor_onset",
            "actuator_onset",
            "sensor_gain",
            "sensor_bias",
            "actuator_efficiency",
            "actuator_bias",
        ):
            if len(getattr(self.faults, label)) != M:
                raise ScenarioError(f"faults.{label}: needs {M} values (one per agent)")
        self._check_fault_bounds()
        return self

    def _check_fault_bounds(self) -> None:
        """A faulty agent's magnitudes give the controller's known bounds (`known_bounds`),
        which the control law divides by: a sensor fault's gain must be nonzero (Γ̄), an
        actuator fault's efficiency > 0 (η̄)."""
        f = self.faults
        for label, onsets, values, ok, allowed in (
            ("sensor_gain", f.sensor_onset, f.sensor_gain, lambda v: v != 0, "nonzero"),
            (
                "actuator_efficiency",
                f.actuator_onset,
                f.actuator_efficiency,
                lambda v: v > 0,
                "> 0",
            ),
        ):
            bad = [
                i for i, (t, v) in enumerate(zip(onsets, values)) if math.isfinite(t) and not ok(v)
            ]
            if bad:
                bound = "Gamma_bar" if label == "sensor_gain" else "eta_bar"
                raise ScenarioError(
                    f"faults.{label} = {values[bad[0]]:g} (agent {listed([i + 1 for i in bad])})"
                    f": allowed: {allowed} (a faulty agent's {label.replace('_', ' ')} is the "
                    f"default of the controller's known bound {bound}, docs/scenarios.md)"
                )

    def _check_types(self) -> None:
        """Each structured field has its type (tuples, so that the scenario is hashable, a
        static argument of ``jax.jit``), or `ScenarioError` naming the field."""

        def tuple_of(value: Any, kind: Any) -> bool:
            return isinstance(value, tuple) and all(isinstance(v, kind) for v in value)

        real = (int, float, np.integer, np.floating)
        checks = (
            (
                "topology",
                tuple_of(self.topology, TopologyMode) and bool(self.topology),
                "a non-empty tuple of TopologyMode",
            ),
            (
                "initial_state",
                tuple_of(self.initial_state, tuple)
                and bool(self.initial_state)
                and all(tuple_of(row, real) for row in self.initial_state),
                "a tuple of one tuple of numbers per agent",
            ),
            (
                "faults",
                isinstance(self.faults, Faults)
                and all(
                    tuple_of(getattr(self.faults, f.name), real)
                    for f in dataclasses.fields(Faults)
                    if f.name != "bias_frequency"
                ),
                "a masctl.Faults of tuples of numbers (Faults.none(M), Faults.paper(M))",
            ),
            ("leader", tuple_of(self.leader, Sinusoid), "a tuple of Sinusoid"),
            (
                "disturbance",
                tuple_of(self.disturbance, tuple)
                and all(tuple_of(k, Sinusoid) for k in self.disturbance),
                "a tuple of one tuple of Sinusoid per state",
            ),
            ("rbf_centers", tuple_of(self.rbf_centers, real), "a tuple of numbers"),
            ("integrator", isinstance(self.integrator, str), "text: 'rk4' or 'euler'"),
            ("plant", isinstance(self.plant, str), "text: a plant's name"),
            ("name", isinstance(self.name, str), "text"),
        )
        for label, ok, allowed in checks:
            if not ok:
                raise ScenarioError(
                    f"{label} = {shown_value(getattr(self, label))}: allowed: {allowed}"
                )
        for label in (
            "horizon",
            "dt",
            "noise_amplitude",
            "rbf_width",
            "theta0",
            "phi_hat0",
            "r_hat0",
            "divergence_bound",
        ):
            value = getattr(self, label)
            if isinstance(value, bool) or not isinstance(value, real):
                raise ScenarioError(f"{label} = {shown_value(value)}: allowed: a number")

    def _check_magnitudes(self) -> None:
        """Every number finite and within `MAGNITUDE_LIMIT`; the initial state below
        ``divergence_bound`` (beyond it the run is flagged diverged at step 0)."""
        f = self.faults
        terms = [
            (f"leader terms[{j + 1}].{key}", v)
            for j, t in enumerate(self.leader)
            for key, v in dataclasses.asdict(t).items()
        ] + [
            (f"disturbance terms[{k + 1}][{j + 1}].{key}", v)
            for k, state in enumerate(self.disturbance)
            for j, t in enumerate(state)
            for key, v in dataclasses.asdict(t).items()
        ]
        groups: tuple[tuple[str, Any], ...] = (
            ("initial_state", [x for row in self.initial_state for x in row]),
            ("theta0", [self.theta0]),
            ("phi_hat0", [self.phi_hat0]),
            ("r_hat0", [self.r_hat0]),
            ("noise_amplitude", [self.noise_amplitude]),
            ("rbf_centers", self.rbf_centers),
            ("faults.sensor_gain", f.sensor_gain),
            ("faults.sensor_bias", f.sensor_bias),
            ("faults.actuator_efficiency", f.actuator_efficiency),
            ("faults.actuator_bias", f.actuator_bias),
            ("faults.bias_frequency", [f.bias_frequency]),
        )
        named = [(label, v) for label, values in groups for v in values] + terms
        for label, v in named:
            number = isinstance(v, int | float | np.integer | np.floating)
            if not (number and abs(v) <= MAGNITUDE_LIMIT):
                raise ScenarioError(
                    f"{label}: {shown_value(v)}; allowed: finite numbers of magnitude <= "
                    f"{MAGNITUDE_LIMIT:g}"
                )
        for label in ("sensor_onset", "actuator_onset"):
            if any(
                not isinstance(t, int | float | np.number) or math.isnan(t)
                for t in getattr(f, label)
            ):
                raise ScenarioError(f"faults.{label}: allowed: times in s (inf: never), not nan")
        top = max(abs(x) for row in self.initial_state for x in row)
        if top > self.divergence_bound:
            raise ScenarioError(
                f"initial_state: a value of magnitude {top:g}; allowed: below divergence_bound "
                f"= {self.divergence_bound:g} (beyond it the run is flagged diverged at step 0)"
            )

    def disturbance_terms(self, k: int) -> tuple[Sinusoid, ...]:
        """Deterministic disturbance terms of state k (0-based), repeating the paper's pattern."""
        return self.disturbance[k % len(self.disturbance)]

    def default_params(self) -> dict[str, np.ndarray]:
        """The paper's gains, this scenario's default fault magnitudes and the known bounds
        that follow from its fault schedule (`known_bounds`)."""
        out = params_mod.default_params(self.n_agents, self.n_states)
        for label in ("sensor_gain", "sensor_bias", "actuator_efficiency", "actuator_bias"):
            out[label] = np.asarray(getattr(self.faults, label), dtype=np.float64)
        out.update(self.known_bounds())
        return out

    def known_bounds(self) -> dict[str, np.ndarray]:
        """The defaults of the controller's known constants from this scenario's faults
        (docs/model.md §7.5): Γ̄_i (``Gamma_bar``, eqs. 15, 17) is agent i's sensor-fault gain
        if it has a sensor fault, else 1; η̄ (``eta_bar``, eq. 11) is agent i's actuator
        efficiency if it has an actuator fault, else 1, one shared value when every agent has
        the same. The paper's scenario gives its stated Γ̄ = [0.34, 1, 1, 1] and η̄ = 0.5."""
        f = self.faults

        def bound(onsets: tuple[float, ...], magnitudes: tuple[float, ...]) -> np.ndarray:
            return np.asarray(
                [m if math.isfinite(t) else 1.0 for t, m in zip(onsets, magnitudes)], np.float64
            )

        eta = bound(f.actuator_onset, f.actuator_efficiency)
        return {
            "Gamma_bar": bound(f.sensor_onset, f.sensor_gain),
            "eta_bar": np.asarray(eta[0]) if np.all(eta == eta[0]) else eta,
        }

    def describe(self) -> dict[str, Any]:
        """A JSON-friendly summary (for manifests and ``--json`` output)."""
        return {
            "name": self.name,
            "agents": self.n_agents,
            "states": self.n_states,
            "horizon": self.horizon,
            "dt": self.dt,
            "steps": self.n_steps,
            "integrator": self.integrator,
            "noise_amplitude": self.noise_amplitude,
            "topology_switch_times": [mode.start for mode in self.topology],
            "sensor_fault_onsets": json_list(self.faults.sensor_onset),
            "actuator_fault_onsets": json_list(self.faults.actuator_onset),
            "rbf_centers": list(self.rbf_centers),
            "rbf_width": self.rbf_width,
            **({"plant": self.plant} if self.plant != "paper" else {}),  # the paper's: unnamed
        }


#: The paper's initial plant state ι_i(0) [choice: signs lost in the text, taken as printed].
PAPER_INITIAL_STATE = ((0.2, 0.2), (0.15, 0.2), (0.1, 0.3), (0.15, 0.3))


def paper_scenario(**overrides: Any) -> Scenario:
    """The paper's Section 4 example: 4 agents, 2 states, faults at 10 s / 15 s, switch at 19 s."""
    base = Scenario(
        topology=paper_modes(),
        initial_state=PAPER_INITIAL_STATE,
        faults=Faults.paper(4),
        name="paper",
    )
    return base.replace(**overrides)


PRESETS = Registry("preset", [("paper", paper_scenario)], error=ScenarioError)


def preset(name: str, **overrides: Any) -> Scenario:
    """A named scenario preset with field overrides."""
    return PRESETS.get(name)(**overrides)


#: Scalar fields a scenario file sets by name, in the order a written scenario lists them.
SCALAR_FIELDS = (
    "name",
    "horizon",
    "dt",
    "integrator",
    "noise_amplitude",
    "rbf_centers",
    "rbf_width",
    "theta0",
    "phi_hat0",
    "r_hat0",
    "divergence_bound",
    "noise_block",
)

#: Fields a ``[scenario]`` table overrides on a preset or on a scenario file it names (with
#: ``noise = false``): the scalar fields but the name, and the plant. The structured fields
#: (topology, faults, initial state, leader, disturbance) come from a scenario file.
OVERRIDES = (*SCALAR_FIELDS[1:], "plant")

#: Structured fields a ``[scenario]`` table may not override, with where they are set instead.
_STRUCTURED = ("leader", "disturbance", "initial_state", "faults", "topology")


def field_refusal(key: str, value: Any) -> str | None:
    """What a file's value for scalar field ``key`` must be when it is not of the field's kind
    (a number, an integer, text, a list of numbers), else None. Values are checked by
    `Scenario.validated`; this checks the kind only."""
    kind = {f.name: f.type for f in dataclasses.fields(Scenario)}[key]
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if kind == "float" and not number:
        return "a number"
    if kind == "int" and (isinstance(value, bool) or not isinstance(value, int)):
        return "an integer"
    if kind == "str" and not isinstance(value, str):
        return "text"
    if key == "rbf_centers" and not (
        isinstance(value, list | tuple)
        and value
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        return "a list of finite numbers, one or more"
    return None


def override_fields(table: Mapping[str, Any]) -> dict[str, Any]:
    """The field changes of a ``[scenario]`` table's overrides (no ``preset``, no ``file``):
    the fields of `OVERRIDES` by name and ``noise = false``; raises `ScenarioError` naming the
    key. Values keep their TOML type (``horizon = 10`` stays an integer), lists become tuples."""
    table = dict(table)
    noise = table.pop("noise", None)
    for key in table:
        if key in _STRUCTURED:
            raise ScenarioError(
                f"[scenario] {key}: set it in a scenario file (docs/scenarios.md) and name it "
                f'with file = "...", or hold the whole scenario inline'
            )
        if key not in OVERRIDES:
            close = difflib.get_close_matches(str(key), OVERRIDES, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(
                f"[scenario] unknown key {shown_value(key)}{hint}; allowed: preset, file, noise, "
                f"{', '.join(sorted(OVERRIDES))}"
            )
    if noise is not None:
        if not isinstance(noise, bool):
            raise ScenarioError(f"[scenario] noise = {noise!r}: allowed values are true, false")
        if not noise:
            table["noise_amplitude"] = 0.0
    for key, value in table.items():
        if (allowed := field_refusal(key, value)) is not None:
            raise ScenarioError(f"[scenario] {key} = {shown_value(value)}: allowed: {allowed}")
    if "rbf_centers" in table:
        table["rbf_centers"] = tuple(float(c) for c in table["rbf_centers"])
    return table


def apply_overrides(base: Scenario, table: Mapping[str, Any]) -> Scenario:
    """``base`` with a ``[scenario]`` table's scalar overrides (`override_fields`), validated."""
    try:
        return base.replace(**override_fields(table))
    except TypeError as err:
        raise ScenarioError(f"[scenario]: {err}") from None


def scenario_from_mapping(table: Mapping[str, Any]) -> Scenario:
    """Build a scenario from a TOML-like table: ``preset`` plus overrides, ``noise = false``."""
    table = dict(table)
    name = table.pop("preset", "paper")
    changes = override_fields(table)
    try:
        return preset(name, **changes)
    except TypeError as err:
        raise ScenarioError(f"[scenario]: {err}") from None
