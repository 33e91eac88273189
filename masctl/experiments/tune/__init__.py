"""``masctl tune``: gradient-based tuning of gains and thresholds (docs/tuning.md).

`spec` reads tuning files; `smoothed` evaluates the hard objective on the tuning seeds, its
smoothed (antithetic) gradient and the final selection; `objective` builds the relaxed
objective and its compiled gradient (the other estimator); `optimise` runs the optax loop,
`checkpoint` saves and restores it; `report` re-simulates with the hard trigger on held-out
seeds and writes the outputs; `tune` does it all.
"""

from masctl.experiments.tune.objective import compiled_gradient, make_objective, relaxed_metrics
from masctl.experiments.tune.optimise import TuneRun, optimise, peak_rss_bytes
from masctl.experiments.tune.report import evaluate, point_of, tune
from masctl.experiments.tune.smoothed import hard_metrics, select, smoothed_step
from masctl.experiments.tune.spec import Tuned, TuneError, TuneSpec, load_spec, parse_spec

__all__ = [
    "TuneError",
    "TuneSpec",
    "Tuned",
    "load_spec",
    "parse_spec",
    "hard_metrics",
    "smoothed_step",
    "select",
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
