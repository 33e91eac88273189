"""The house keeps standing: every module of the package is in docs/architecture.md's map, each
import points to its own layer or a lower one, and the import graph has no circle.

Imports are read from each module's syntax tree, function-level ones included (those under
``if TYPE_CHECKING:`` are not imports at run time and are left out). The few lazy calls that
cross a layer upward or close a circle are listed by name in `LAZY`, each with its reason; each
must stay a function-level import, and an entry that no module needs any more fails the test.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "masctl"

#: The layers from the bottom up, each a set of module prefixes. A module imports its own layer
#: or a lower one. The extension API (parameters, mechanisms, plants and the plug-in loader)
#: sits at the top level of the package, where plug-ins import it, between base and model.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("base", ("masctl.base", "masctl.lazy")),
    ("extension", ("masctl.params", "masctl.mechanisms", "masctl.plants", "masctl.plugins")),
    ("model", ("masctl.model",)),
    ("engine", ("masctl.engine",)),
    ("files", ("masctl.files",)),
    ("analysis", ("masctl.analysis",)),
    ("experiments", ("masctl.experiments",)),
    ("cli", ("masctl.cli",)),
    ("package", ("masctl",)),
)

#: (importer, imported): the lazy imports that go up a layer or close a circle, and why.
LAZY: dict[tuple[str, str], str] = {
    ("masctl.params", "masctl.mechanisms"): "the parameter registry is the core list followed "
    "by the registered mechanisms' parameters, read when asked for (plug-ins register later)",
    ("masctl.params", "masctl.model.metrics"): "a plug-in's parameter may not take a metric's "
    "column name",
    ("masctl.mechanisms.shapes", "masctl.model.loop_params"): "a plug-in is checked by abstract "
    "evaluation against the loop's own parameter pytree",
    ("masctl.plants", "masctl.mechanisms.shapes"): "a plant plug-in is checked by the same "
    "abstract evaluation as a mechanism",
    ("masctl.mechanisms", "masctl.mechanisms.shapes"): "register checks a plug-in by abstract "
    "evaluation, which reads the registries",
    ("masctl.model.topology", "masctl.model.edgelist"): "TopologyMode.from_edges, the "
    "constructor in the file's 1-based convention",
    ("masctl.model.edgelist", "masctl.model.scenario_file"): "an edge list is checked by the "
    "scenario file's reader, so its refusals read as a file's",
    ("masctl.model.structure", "masctl.model.clock"): "a structure's switch and fault steps "
    "are the clock's host-side decisions (switch_steps), which the clock then reads as data",
    ("masctl.engine.runner", "masctl.files.frames"): "BatchResult.to_dataframe and "
    "RunResult.to_dataframe (pandas, optional)",
    ("masctl.files.outputs", "masctl.analysis.plots.canvas"): "an output folder recognises "
    "the figures masctl saved by the stamp the canvas writes",
    ("masctl.files.store.folder", "masctl.experiments.sweep.store"): "a run folder is opened "
    "by its kind, and the kinds are built on the store",
    ("masctl.files.store.folder", "masctl.experiments.search.store"): "as for the sweep's",
    ("masctl.experiments.sweep.spec", "masctl.experiments.sweep.design"): "SweepSpec.design "
    "expands through the design module, which reads the spec",
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _type_checking_lines(tree: ast.Module) -> set[int]:
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.body:
                lines.update(range(child.lineno, (child.end_lineno or child.lineno) + 1))
    return lines


def _target(name: str) -> str:
    """The module an imported dotted name belongs to (a module, or the one defining a name)."""
    while name not in MODULES and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


def imports(name: str) -> dict[str, bool]:
    """The masctl modules ``name`` imports at run time -> whether every such import of it sits
    inside a function (lazy)."""
    path = MODULES[name]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skipped = _type_checking_lines(tree)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    functions = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]
    inside = set()
    for f in functions:
        inside.update(range(f.lineno, (f.end_lineno or f.lineno) + 1))
    found: dict[str, bool] = {}
    for node in ast.walk(tree):
        if not isinstance(node, ast.Import | ast.ImportFrom) or node.lineno in skipped:
            continue
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([base] if base else []))
            targets = [f"{base}.{a.name}" for a in node.names]
        for target in targets:
            if not target.startswith("masctl"):
                continue
            module = _target(target)
            if module != name:
                lazy = node.lineno in inside
                found[module] = found.get(module, True) and lazy
    return found


GRAPH = {name: imports(name) for name in MODULES}


def layer(name: str) -> int:
    best, rank = -1, -1
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (name == prefix or name.startswith(prefix + ".")) and len(prefix) > best:
                best, rank = len(prefix), i
    assert rank >= 0, f"{name}: in no layer of LAYERS"
    return rank


def test_the_package_has_at_most_four_top_level_modules():
    modules = sorted(p.name for p in PACKAGE.glob("*.py") if p.name != "__init__.py")
    assert len(modules) <= 4, modules
    folders = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists()}
    layered = {prefix.split(".")[1] for _, ps in LAYERS for prefix in ps if "." in prefix}
    assert folders <= layered, folders - layered


def test_every_module_is_in_some_layer():
    for name in MODULES:
        layer(name)


def test_no_import_points_to_a_higher_layer_but_the_named_lazy_ones():
    upward = [
        f"{a} ({LAYERS[layer(a)][0]}) -> {b} ({LAYERS[layer(b)][0]})"
        for a, targets in GRAPH.items()
        for b in targets
        if layer(b) > layer(a) and (a, b) not in LAZY
    ]
    assert upward == []


def test_the_named_lazy_imports_exist_and_stay_inside_functions():
    for (a, b), reason in LAZY.items():
        assert reason
        assert b in GRAPH[a], f"{a} no longer imports {b}: drop it from LAZY"
        assert GRAPH[a][b], f"{a} imports {b} at module level; LAZY names function-level imports"


def test_the_import_graph_without_the_named_lazy_imports_has_no_circle():
    edges = {a: [b for b in t if (a, b) not in LAZY and a != "masctl"] for a, t in GRAPH.items()}
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in edges.get(node, ()):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        state[node] = 2
        path.pop()
        return None

    for node in sorted(edges):
        if node not in state:
            circle = visit(node)
            assert circle is None, " -> ".join(circle)


def test_the_graph_reader_sees_function_level_and_relative_imports(tmp_path):
    """The reader itself: a lazy import is marked lazy, a top-level one not (break `imports`
    and this fails before the layering tests pass vacuously)."""
    assert GRAPH["masctl.engine.runner"]["masctl.engine.simulation"] is False
    assert GRAPH["masctl.engine.runner"]["masctl.files.frames"] is True
    assert len(GRAPH) == len(MODULES) >= 100
    assert sum(len(t) for t in GRAPH.values()) > 300


# --- the map of docs/architecture.md ---------------------------------------------------------

MAP_HEADING = "## The module map"


def mapped_paths() -> set[str]:
    """The paths (relative to masctl/) the map names: an indented tree, one entry or several
    joined by ", " per line before its description, folders ending in "/"."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    block = text.split(MAP_HEADING, 1)[1].split("```", 2)[1]
    stack: list[tuple[int, str]] = []
    found: set[str] = set()
    for line in block.splitlines()[1:]:
        if not line.strip() or line.strip().startswith("#"):
            continue
        indent = len(line) - len(line.lstrip(" "))
        entry = re.split(r"\s{2,}", line.strip(), maxsplit=1)[0]
        if not re.fullmatch(r"(\w+\.py|\w+/)(, (\w+\.py|\w+/))*", entry):
            continue  # a description's continuation line
        while stack and stack[-1][0] >= indent:
            stack.pop()
        prefix = "/".join(name.rstrip("/") for _, name in stack)
        for name in entry.split(", "):
            path = f"{prefix}/{name}" if prefix else name
            found.add(path)
            if name.endswith("/"):
                stack.append((indent, name))
    return {p.removeprefix("masctl/") for p in found if p != "masctl/"}


def test_every_module_is_in_the_architecture_map_and_the_map_names_only_modules():
    paths = mapped_paths()
    files = {p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob("*.py")}
    folders = {p.relative_to(PACKAGE).as_posix() + "/" for p in PACKAGE.rglob("*") if p.is_dir()}
    folders = {f for f in folders if "__pycache__" not in f}
    expected = {f for f in files if not f.endswith("__init__.py") or f == "__init__.py"}
    assert sorted(expected - paths) == []
    assert sorted(paths - expected - folders) == []


@pytest.mark.parametrize("text", ['"results.csv"', "'results.csv'"])
def test_the_results_file_name_is_spelled_in_the_store_only(text):
    spelled = [
        p.relative_to(PACKAGE).as_posix()
        for p in PACKAGE.rglob("*.py")
        if text in p.read_text(encoding="utf-8")
    ]
    assert len(spelled) <= 2, spelled


def test_the_extension_api_is_importable_from_the_package():
    import masctl
    from masctl.mechanisms import Alias, Mechanism, Relaxed, Step, threshold
    from masctl.params import ParamSpec
    from masctl.plants import Plant

    for value in (Alias, Mechanism, Relaxed, Step, threshold, ParamSpec, Plant):
        assert getattr(masctl, value.__name__) is value


def test_no_version_literal_sits_in_the_package():
    """The version has one source, pyproject.toml; the package reads it (base/version.py)."""
    import tomllib

    import masctl

    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert masctl.__version__ == version
    literals = [
        f"{path.relative_to(PACKAGE)}:{node.lineno}"
        for path in PACKAGE.rglob("*.py")
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
        if isinstance(node, ast.Constant) and node.value == version
    ]
    assert literals == []
