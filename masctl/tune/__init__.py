"""``masctl tune``: gradient-based tuning of gains and thresholds (docs/tuning.md).

`spec` reads tuning files, `objective` builds the relaxed objective and its compiled gradient,
`optimise` runs the optax loop, `report` re-simulates with the hard trigger and writes the
outputs; `tune` does all four.
"""

from masctl.tune.objective import compiled_gradient, make_objective, relaxed_metrics
from masctl.tune.optimise import TuneRun, optimise, peak_rss_bytes
from masctl.tune.report import evaluate, point_of, tune
from masctl.tune.spec import Tuned, TuneError, TuneSpec, load_spec, parse_spec

__all__ = [
    "TuneError",
    "TuneSpec",
    "Tuned",
    "load_spec",
    "parse_spec",
    "relaxed_metrics",
    "make_objective",
    "compiled_gradient",
    "TuneRun",
    "optimise",
    "peak_rss_bytes",
    "evaluate",
    "point_of",
    "tune",
]
