"""``masctl scenario FILE --export PATH``: a scenario's network as a file (docs/scenarios.md,
"Exporting a network").

The suffix picks the format: ``.csv`` the scenario file's ``edges_csv`` (``from,to,weight``,
the leader's edges printed as the ``leader_edges`` to put beside it), ``.graphml`` and
``.json`` (networkx's node-link data) the `masctl.model.netx.to_networkx` graph. A scenario of K > 1
modes writes one file per mode, ``STEM.mode1.SUFFIX`` .. ``STEM.modeK.SUFFIX``. An existing file
is replaced only when masctl wrote it (a GraphML or JSON graph whose ``written_by`` is
`WRITER`) or with ``force``: a CSV has no room for that mark, so an existing one needs
``force``. Every target is checked before the first is written.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from masctl.base.atomic import atomic_write
from masctl.files.outputs import OutputError, claim_file
from masctl.model.edgelist import edges_csv_text, file_edges
from masctl.model.scenario import Scenario
from masctl.model.topology import TopologyMode

FORMATS = (".csv", ".graphml", ".json")
_SUFFIXES = ", ".join(FORMATS)
_ALLOWED = f"allowed: a file name ending in {_SUFFIXES}"
#: The graph attribute that marks a GraphML or JSON file as masctl's export.
WRITER = "masctl scenario --export"


def export_paths(path: Path, n_modes: int) -> list[Path]:
    """The file of each mode: ``path`` itself for one mode, else ``STEM.modeK.SUFFIX``."""
    if n_modes == 1:
        return [path]
    return [path.with_name(f"{path.stem}.mode{k + 1}{path.suffix}") for k in range(n_modes)]


def _written_by_masctl(path: Path) -> bool:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return False
    if path.suffix == ".json":
        try:
            doc = json.loads(text)
        except ValueError:
            return False
        graph = doc.get("graph") if isinstance(doc, dict) else None
        return isinstance(graph, dict) and graph.get("written_by") == WRITER
    return path.suffix == ".graphml" and f">{WRITER}</data>" in text


def _refuse_folder(path: Path) -> None:
    if path.is_dir():
        raise OutputError(f"--export {path}: is a folder; {_ALLOWED}")


def check_target(path: Path, force: bool) -> bool:
    """Raise `OutputError` unless ``path`` may be written (`masctl.files.outputs.claim_file`, and
    its folder must exist); True when it replaces a file."""
    if not path.is_dir() and not path.parent.is_dir():
        raise OutputError(f"--export {path}: the folder {path.parent} does not exist")
    csv = path.suffix.lower() == ".csv"
    reason = "a CSV file carries no mark of who wrote it" if csv else f"was not written by {WRITER}"
    replaces = path.exists() or path.is_symlink()
    claim_file(path, _written_by_masctl, WRITER, force, "--export", reason=reason, allowed=_ALLOWED)
    return replaces


def mode_text(mode: TopologyMode, suffix: str) -> str:
    """The text of one mode's file in the format of ``suffix``."""
    if suffix == ".csv":
        return edges_csv_text(mode)
    from masctl.model.netx import _networkx, to_networkx

    nx = _networkx()
    graph = to_networkx(mode)
    graph.graph["written_by"] = WRITER
    if suffix == ".json":
        return json.dumps(nx.node_link_data(graph, edges="edges"), indent=1) + "\n"
    return "\n".join(nx.generate_graphml(graph)) + "\n"


def export(scenario: Scenario, target: str, force: bool = False) -> list[Path]:
    """Write ``scenario``'s modes to ``target`` (see the module docstring); returns the paths.
    Raises `OutputError` for an unknown suffix or a target it may not write."""
    path = Path(target)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise OutputError(
            f"--export {target}: unknown format {path.suffix or '(no suffix)'!r}; allowed: "
            f"{', '.join(FORMATS)} (the edges_csv file, GraphML, networkx node-link JSON)"
        )
    _refuse_folder(path)
    paths = export_paths(path, len(scenario.topology))
    texts = [mode_text(mode, suffix) for mode in scenario.topology]
    replaced = [p for p in paths if check_target(p, force)]
    for p in replaced:
        print(f"note: replacing {p}", file=sys.stderr)
    for p, text in zip(paths, texts):
        try:
            atomic_write(p, text)
        except OSError as err:
            raise OutputError(f"--export {p}: cannot write there ({err.strerror})") from None
    return paths


def modes_snippet(scenario: Scenario, paths: list[Path]) -> str:
    """The ``[[modes]]`` tables that read the exported CSV files back (paths as written)."""
    from masctl.model.scenario_file import toml_text

    modes = []
    for mode, p in zip(scenario.topology, paths):
        _, leader = file_edges(mode)
        modes.append({"start": mode.start, "edges_csv": str(p), "leader_edges": leader})
    return toml_text({"modes": modes})


def export_and_report(scenario: Scenario, target: str, force: bool, quiet: bool) -> None:
    """`export`, then (unless ``quiet``) name the files on stdout, and for a CSV the
    ``[[modes]]`` tables that read them back."""
    paths = export(scenario, target, force)
    if quiet:
        return
    for p in paths:
        print(f"exported: {p}")
    if paths[0].suffix.lower() == ".csv":
        print("# the [[modes]] of a scenario file that reads them back (edges_csv is relative")
        print("# to the scenario file):")
        print(modes_snippet(scenario, paths), end="")
