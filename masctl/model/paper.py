"""What the paper states: its Table 2, its headline ratios, and the designs they describe.

The paper's gains are the defaults of the parameter registry (`masctl.params.PARAMETERS`) and its
scenario is `masctl.paper_scenario`; this module holds the rest: the three trigger mechanisms as
values of ``H`` (eq. 10), the four designs of Section 4, the reported numbers (docs/model.md §6)
and the ratios the paper derives from them. The triggers a run may choose (the paper's three
and the field's periodic, dynamic and continuous ones, docs/model.md §4.3-§4.4) are the
mechanism registry's (`masctl.mechanisms.triggers`).
"""

from __future__ import annotations

from dataclasses import dataclass

from masctl import mechanisms
from masctl.params import ParameterError

#: ``H`` of each mechanism of eq. (10): FT = fixed threshold (H = 0), RT = relative threshold
#: (H = inf), ST = switching threshold at the paper's level (the registry's default of H); from
#: the event mechanism's aliases (`masctl.mechanisms.event`).
MECHANISM_H: dict[str, float] = mechanisms.fixed_levels("H")


def mechanism_H(mechanism: str) -> float:
    """``H`` for a named mechanism (FT, RT or ST; case-insensitive), eq. (10)."""
    key = mechanism.upper()
    if key not in MECHANISM_H:
        raise ParameterError(f"trigger {mechanism!r}: allowed values are {', '.join(MECHANISM_H)}")
    return MECHANISM_H[key]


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
    "MECHANISM_H",
    "mechanism_H",
    "Design",
    "DESIGNS",
    "TABLE2",
    "Ratio",
    "RATIOS",
]
