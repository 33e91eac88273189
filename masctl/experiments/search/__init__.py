"""Multi-objective search over a box of parameters (``masctl search``, docs/search.md): batched
generations of hard-trigger runs, each one `masctl.simulate_batch` call, proposed by a stateless
method from every result so far (`methods`); the file format (`spec`), the generations and
resume (`execute`), the results directory (`store`) and the figure (`report`)."""

from masctl.experiments.search.execute import SearchOutcome, run_search
from masctl.experiments.search.methods import METHODS, Archive, make_method
from masctl.experiments.search.spec import (
    SEARCH_KEYS,
    SearchError,
    SearchSpec,
    load_search,
    parse_search,
)
from masctl.experiments.search.store import SUMMARY_COLUMNS, SearchStore

__all__ = [
    "SUMMARY_COLUMNS",
    "SearchOutcome",
    "run_search",
    "METHODS",
    "Archive",
    "make_method",
    "SEARCH_KEYS",
    "SearchError",
    "SearchSpec",
    "load_search",
    "parse_search",
    "SearchStore",
]
