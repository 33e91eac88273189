"""What the paper states: its Table 2, its headline ratios, and the designs they describe.

The paper's gains are the defaults of the parameter registry (`masctl.params.PARAMETERS`) and its
scenario is `masctl.paper_scenario`; this module holds the rest: the three trigger mechanisms as
values of ``H`` (eq. 10), the four designs of Section 4, the reported numbers (docs/model.md §6)
and the ratios the paper derives from them. It also names the triggers a run may choose
(`TRIGGERS`): the paper's three and the field's periodic, dynamic and continuous ones, which
masctl compares them with (docs/model.md §4.3-§4.4).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass

from masctl.params import ParameterError, spec_of
from masctl.trigger import CONTINUOUS, DYNAMIC, EVENT, MECHANISMS, PERIODIC

#: Horizon of the paper's simulation [s] [choice: the paper does not state it; docs/model.md §7].
HORIZON = 30.0

#: ``H`` of each mechanism of eq. (10): FT = fixed threshold (H = 0), RT = relative threshold
#: (H = inf), ST = switching threshold at the paper's level (the registry's default of H).
MECHANISM_H: dict[str, float] = {"FT": 0.0, "RT": math.inf, "ST": float(spec_of("H", 2).default)}


def mechanism_H(mechanism: str) -> float:
    """``H`` for a named mechanism (FT, RT or ST; case-insensitive), eq. (10)."""
    key = mechanism.upper()
    if key not in MECHANISM_H:
        raise ParameterError(f"trigger {mechanism!r}: allowed values are {', '.join(MECHANISM_H)}")
    return MECHANISM_H[key]


#: The trigger of a run, by name, and its mechanism code (the parameter ``mechanism``): FT, RT
#: and ST are the event mechanism of eq. (10) with ``H`` = 0 / inf / the point's H (0.6 unless
#: set); periodic, dynamic and continuous keep the run's ``H`` for the control law (11).
TRIGGERS: dict[str, int] = {
    "FT": EVENT,
    "RT": EVENT,
    "ST": EVENT,
    "periodic": PERIODIC,
    "dynamic": DYNAMIC,
    "continuous": CONTINUOUS,
}


def trigger_name(name: str) -> str:
    """The canonical spelling of a trigger name (case-insensitive), or a `ParameterError` that
    suggests the closest one."""
    canonical = {key.lower(): key for key in TRIGGERS}
    key = str(name).lower()
    if key in canonical:
        return canonical[key]
    close = difflib.get_close_matches(key, list(canonical), n=1, cutoff=0.5)
    hint = f" Did you mean {canonical[close[0]]!r}?" if close else ""
    allowed = ", ".join(repr(key) for key in TRIGGERS)
    raise ParameterError(f"trigger {name!r}: unknown.{hint} Allowed: {allowed}")


def trigger_overrides(name: str) -> dict[str, float]:
    """The parameters a named trigger sets for one run (``--trigger``): ``mechanism``, and
    ``H`` for FT / RT / ST (0, inf, 0.6)."""
    name = trigger_name(name)
    out = {"mechanism": float(TRIGGERS[name])}
    if name in MECHANISM_H:
        out["H"] = MECHANISM_H[name]
    return out


def trigger_label(mechanism: float, H: float) -> str:
    """The trigger name of a run from its ``mechanism`` code and ``H`` (FT for H = 0, RT for
    H = inf, ST for any other H under the event mechanism)."""
    code = int(mechanism)
    if code != EVENT:
        return MECHANISMS[code]  # the names of the field's mechanisms are their trigger names
    return "FT" if H == 0 else "RT" if math.isinf(H) else "ST"


@dataclass(frozen=True)
class Design:
    """One design of the paper's Section 4: trigger mechanism (as ``H``) and observer on/off."""

    name: str
    label: str
    H: float
    observer: float


DESIGNS = (
    Design("FT", "FT (fixed threshold, H = 0)", MECHANISM_H["FT"], 1.0),
    Design("RT", "RT (relative threshold, H = inf)", MECHANISM_H["RT"], 1.0),
    Design("ST", f"ST (switching threshold, H = {MECHANISM_H['ST']:g})", MECHANISM_H["ST"], 1.0),
    Design("ST-no-observer", "ST without observer", MECHANISM_H["ST"], 0.0),
)

#: The paper's Table 2 (follower 1, T = 30 s) and its no-observer MAE: update count
#: (``triggers``) and MAE per design; ``None`` where the paper reports nothing.
TABLE2: dict[str, dict[str, float | None]] = {
    "FT": {"triggers": 1295, "mae": 0.012613},
    "RT": {"triggers": 2339, "mae": 0.012056},
    "ST": {"triggers": 1407, "mae": 0.011986},
    "ST-no-observer": {"triggers": None, "mae": 0.014141},
}


@dataclass(frozen=True)
class Ratio:
    """A relative improvement ``100 (ref - new) / ref`` [%] of ``metric`` of follower 1."""

    key: str
    claim: str
    metric: str
    new: str
    ref: str
    paper_stated: float | None
    source: str


#: The headline ratios as Section 4 and Table 2 state them, and the abstract's wording, which
#: swaps FT and RT (and so contradicts the paper's own table; docs/model.md §6).
RATIOS = (
    Ratio(
        "st_vs_rt_triggers",
        "ST vs RT: fewer updates",
        "triggers",
        "ST",
        "RT",
        39.8,
        "Section 4 / Table 2",
    ),
    Ratio("st_vs_ft_mae", "ST vs FT: lower MAE", "mae", "ST", "FT", 5.0, "Section 4 / Table 2"),
    Ratio(
        "observer_vs_none_mae",
        "observer vs none (ST): lower MAE",
        "mae",
        "ST",
        "ST-no-observer",
        15.2,
        "Section 4 / abstract",
    ),
    Ratio(
        "abstract_st_vs_ft_triggers",
        "abstract's wording: ST vs FT, fewer updates",
        "triggers",
        "ST",
        "FT",
        39.8,
        "abstract / contributions (names swapped)",
    ),
    Ratio(
        "abstract_st_vs_rt_mae",
        "abstract's wording: ST vs RT, lower MAE",
        "mae",
        "ST",
        "RT",
        5.0,
        "abstract / contributions (names swapped)",
    ),
)

__all__ = [
    "HORIZON",
    "MECHANISM_H",
    "mechanism_H",
    "TRIGGERS",
    "trigger_name",
    "trigger_overrides",
    "trigger_label",
    "Design",
    "DESIGNS",
    "TABLE2",
    "Ratio",
    "RATIOS",
]
