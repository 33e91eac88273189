"""Per-agent metrics accumulated in the scan carry (docs/model.md §5): memory flat in the
horizon."""

from __future__ import annotations

from typing import NamedTuple

from masctl.lazy import jnp

#: Every per-agent metric of a run, in the order tables and outputs list them. ``triggers`` is
#: the update count (the initial transmission included), under this one name in every output:
#: tables, CSV, JSON and figures.
METRIC_NAMES = ("mae", "mae_true", "triggers", "min_inter_event", "mean_inter_event")

#: The metrics a communication-accuracy front can put on its axes (`masctl pareto --x / --y`).
COMMUNICATION = ("triggers",)
ACCURACY = ("mae", "mae_true")

#: Larger than any gap in steps, so the first real gap always replaces it.
_NO_GAP = 2**31 - 1


class Accumulators(NamedTuple):
    """Running sums and event bookkeeping, each ``(M, B)`` except ``diverged`` ``(B,)``.

    Update instants are kept as step indices (exact integers); the first one is the initial
    transmission at step 0, so the sum of gaps is simply ``last_event``.
    """

    abs_tau: jnp.ndarray  # Σ_s |τ_{i,1}(t_s)|
    abs_true: jnp.ndarray  # Σ_s |ι_{i,1}(t_s) - κ_i y_d(t_s)|
    triggers: jnp.ndarray  # updates, the initial transmission included (float: the relaxed
    # trigger counts fractional updates)
    last_event: jnp.ndarray  # step index of the latest update instant
    min_gap: jnp.ndarray  # smallest gap (steps) between distinct update instants
    gaps: jnp.ndarray  # number of such gaps
    diverged: jnp.ndarray  # any state non-finite or beyond the bound at a step start


def initial(shape, dtype) -> Accumulators:
    """Accumulators after the initial transmission v(0) = w(0) (one update at step 0)."""
    M, B = shape
    zeros_i = jnp.zeros(shape, jnp.int32)
    return Accumulators(
        jnp.zeros(shape, dtype),
        jnp.zeros(shape, dtype),
        jnp.ones(shape, dtype),
        zeros_i,
        jnp.full(shape, _NO_GAP, jnp.int32),
        zeros_i,
        jnp.zeros((B,), bool),
    )


def clear_sums(acc: Accumulators) -> Accumulators:
    """The same accumulators with zeroed error sums (block-wise summation for accuracy)."""
    return acc._replace(abs_tau=jnp.zeros_like(acc.abs_tau), abs_true=jnp.zeros_like(acc.abs_true))


def accumulate(acc: Accumulators, abs_tau, abs_true, fired, step, valid, bad) -> Accumulators:
    """Add one step start ``step``; ``valid`` is False on the padding steps past the horizon."""
    count = jnp.where(valid, fired.astype(acc.triggers.dtype), 0.0)
    fired = (fired > 0.5) & valid
    distinct = fired & (step > acc.last_event)
    gap = step - acc.last_event
    return Accumulators(
        abs_tau=acc.abs_tau + jnp.where(valid, abs_tau, 0.0),
        abs_true=acc.abs_true + jnp.where(valid, abs_true, 0.0),
        triggers=acc.triggers + count,
        last_event=jnp.where(distinct, step, acc.last_event),
        min_gap=jnp.where(distinct, jnp.minimum(acc.min_gap, gap), acc.min_gap),
        gaps=acc.gaps + distinct.astype(jnp.int32),
        diverged=acc.diverged | (bad & valid),
    )


def merge_sums(total: Accumulators, block: Accumulators) -> Accumulators:
    """Fold a block's error sums into the running totals (the rest is carried as is)."""
    return block._replace(
        abs_tau=total.abs_tau + block.abs_tau, abs_true=total.abs_true + block.abs_true
    )


def finalize(acc: Accumulators, n_steps: int, dt: float) -> dict:
    """Metrics per agent; NaN where an agent has < 2 distinct update instants or the run
    diverged (a diverged run reports NaN everywhere but ``diverged``)."""
    dtype = acc.abs_tau.dtype
    nan = jnp.asarray(jnp.nan, dtype)
    has_gap = acc.gaps > 0
    out = {
        "mae": acc.abs_tau / n_steps,
        "mae_true": acc.abs_true / n_steps,
        "triggers": acc.triggers,
        "min_inter_event": jnp.where(has_gap, acc.min_gap.astype(dtype) * dt, nan),
        "mean_inter_event": jnp.where(
            has_gap, acc.last_event.astype(dtype) * dt / jnp.maximum(acc.gaps, 1), nan
        ),
    }
    bad = acc.diverged[None, :]
    out = {name: jnp.where(bad, nan, value) for name, value in out.items()}
    out["diverged"] = acc.diverged
    return out
