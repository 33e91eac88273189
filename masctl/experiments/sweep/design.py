"""A sweep's design: the swept values of a set of point ids, as results-table columns and as
batched simulator parameters (`Design`). Grid axes are mixed-radix digits of the grid index (the
last axis fastest); a branched ``trigger`` axis writes each mechanism's sub-grid into its own
rows; random axes come from the design's unit samples or from explicit values (a search's
points)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from masctl import mechanisms

if TYPE_CHECKING:
    from masctl.experiments.sweep.spec import Axis, RandomAxis, SweepSpec


@dataclass
class Design:
    """Columns for the results table (``columns``, values as written) and the simulator's
    batched parameters (``batched``: name -> ``(P,)`` or ``(P, M)``) for a set of points."""

    columns: dict[str, np.ndarray]
    batched: dict[str, np.ndarray]


def trigger_parameters(names: np.ndarray, H: np.ndarray) -> dict[str, np.ndarray]:
    """What the categorical ``trigger`` axis sets for points with the trigger ``names`` (``(P,)``
    of `masctl.mechanisms.triggers`): ``mechanism`` ``(P,)``, and ``H`` (the points' own,
    ``(P,)`` or ``(P, M)``) with the values the names fix written in (FT's 0 and RT's inf); ST
    and the other mechanisms keep the point's ``H`` (swept or fixed)."""
    names = np.asarray(names, dtype=object)
    mechanism = np.asarray([mechanisms.triggers()[name] for name in names], dtype=np.float64)
    H = np.array(H, dtype=np.float64)
    for name in dict.fromkeys(names):
        for key, value in mechanisms.alias(name).fixed.items():
            if key == "H":
                H[names == name] = value
    return {"mechanism": mechanism, "H": H}


def _digits(index: np.ndarray, sizes: list[int]) -> list[np.ndarray]:
    """Mixed-radix digits of ``index``, the last size varying fastest."""
    digits = []
    for size in reversed(sizes):
        digits.append(index % size)
        index = index // size
    return digits[::-1]


class _Columns:
    """The swept columns and batched parameters of a design under construction."""

    def __init__(self, spec: SweepSpec, n_points: int):
        self.spec, self.P, self.M = spec, n_points, spec.scenario.n_agents
        self.columns: dict[str, np.ndarray] = {}
        self.batched: dict[str, np.ndarray] = {}

    def _leaf(self, name: str, per_agent: bool) -> np.ndarray:
        """The batched leaf of ``name``, created from the base value; ``(P, M)`` when needed."""
        current = self.batched.get(name)
        if current is None:
            base = np.asarray(self.spec.base_params[name], np.float64)
            if per_agent or (base.ndim == 1 and not np.all(base == base[0])):
                current = np.tile(np.broadcast_to(base, (self.M,)), (self.P, 1))
            else:
                current = np.full(self.P, float(base.reshape(-1)[0]))
        elif per_agent and current.ndim == 1:
            current = np.repeat(current[:, None], self.M, axis=1)
        self.batched[name] = current
        return current

    def set(self, axis: Axis | RandomAxis, values: np.ndarray, rows=slice(None)) -> None:
        """Write an axis' values (for ``rows``) into its columns and its batched leaf."""
        vector = axis.vector
        leaf = self._leaf(axis.name, axis.agent is not None or vector)
        if leaf.ndim == 1:
            leaf[rows] = values
        elif axis.agent is not None:
            leaf[rows, axis.agent - 1] = values
        else:
            leaf[rows, :] = values if vector else values[:, None]
        names = axis.columns(self.M)
        for j, name in enumerate(names):
            if name not in self.columns:
                self.columns[name] = self._base_column(axis, j)
            self.columns[name][rows] = values[:, j] if vector else values

    def _base_column(self, axis: Axis | RandomAxis, j: int) -> np.ndarray:
        """A column's value in rows the axis does not reach (another trigger's sub-grid): the
        base value, NaN for a scalar column over per-agent base values that differ."""
        base = np.broadcast_to(np.asarray(self.spec.base_params[axis.name], np.float64), (self.M,))
        if axis.agent is not None or axis.vector:
            value = base[(axis.agent or j + 1) - 1]
        else:
            value = base[0] if np.all(base == base[0]) else np.nan
        return np.full(self.P, value)


def expand_design(
    spec: SweepSpec, points: np.ndarray, random_values: np.ndarray | None = None
) -> Design:
    """The `Design` of point ids ``points``; ``random_values`` ``(P, n_random_axes)`` replace
    the design's own random samples (a search's points)."""
    n_samples = max(spec.samples, 1)
    grid_index, sample_index = points // n_samples, points % n_samples
    out = _Columns(spec, len(points))
    trigger = None
    digits = _digits(grid_index, [axis.size for axis in spec.grid])
    for axis, digit in zip(spec.grid, digits):
        if axis.name == "trigger":
            trigger = _trigger_axis(out, axis, digit)
            continue
        values = np.asarray(axis.values, dtype=np.float64)[digit]
        out.set(axis, values)
    if spec.random_axes:
        if random_values is None:  # the design's own samples (a search passes its points)
            unit = spec.unit_samples(sample_index)
            random_values = np.stack(
                [a.scale(unit[:, j]) for j, a in enumerate(spec.random_axes)], axis=1
            )
        for j, random_axis in enumerate(spec.random_axes):
            out.set(random_axis, random_values[:, j])
    columns, batched = out.columns, out.batched
    if trigger is not None:  # after every axis: FT / RT fix H, the others keep the point's H
        H = out._leaf("H", per_agent=False)
        batched.update(trigger_parameters(trigger, H))
    return Design(columns, batched)


def _trigger_axis(out: _Columns, axis: Axis, digit: np.ndarray) -> np.ndarray:
    """The trigger names of the points (``(P,)``, objects); a branched axis also writes each
    trigger's sub-grid values into its own rows. The ``trigger`` column comes first."""
    out.columns[axis.key] = names = np.empty(len(digit), dtype=object)
    if not axis.branches:
        names[:] = np.asarray(axis.values, dtype=object)[digit]
        return names
    sizes = [math.prod(len(a.values) for a in sub) for sub in axis.branches]
    starts = np.cumsum([0, *sizes])
    branch = np.searchsorted(starts, digit, side="right") - 1
    names[:] = np.asarray(axis.values, dtype=object)[branch]
    for b, sub in enumerate(axis.branches):
        rows = np.flatnonzero(branch == b)
        local = _digits(digit[rows] - starts[b], [len(a.values) for a in sub])
        for sub_axis, sub_digit in zip(sub, local):
            out.set(sub_axis, np.asarray(sub_axis.values, dtype=np.float64)[sub_digit], rows)
    return names
