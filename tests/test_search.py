"""``masctl search`` (masctl.experiments.search): the [search] table, the methods on a problem with
a known front, the generations, determinism, resume and budget extension, and the outputs that
``masctl pareto`` reads."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from strict_json import loads as strict_loads

from masctl.analysis.fronts import run_pareto
from masctl.analysis.pareto import hypervolume
from masctl.cli import main
from masctl.experiments.search import METHODS, SearchError, load_search, parse_search, run_search
from masctl.experiments.search.methods import Archive, initial_design, make_method
from masctl.experiments.search.methods.surrogate import fit_log_quadratic, greedy_improvement
from masctl.experiments.sweep import SweepError, parse_sweep
from masctl.files.results import load_results, read_csv

#: 3 generations of 32 points x 2 seeds = 64 runs of 200 RK4 steps: one compiled shape for
#: every simulating test of this file.
TINY = """\
[scenario]
horizon = 0.2

[search]
budget = 192
batch = 64
seed = 7
agent = 1

[search.axes]
c1 = { low = 5.0, high = 40.0, log = true }
varpi2 = { low = 0.03, high = 0.6, log = true }
H = { low = 0.0, high = 1.5 }

[run]
seeds = 2
base_seed = 3
"""


@pytest.fixture(scope="module")
def tiny_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("searchfile") / "tiny.search.toml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def finished(tiny_file, tmp_path_factory) -> Path:
    """An uninterrupted search of the tiny file."""
    out = tmp_path_factory.mktemp("search") / "out"
    outcome = run_search(tiny_file, out, progress=False)
    assert outcome.generations_run == 3 and outcome.runs_run == 192
    assert outcome.results == out / "results.csv"
    return out


# --- the search file ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "change, key, fragment",
    [
        ("budjet = 9", "[search] budjet", "did you mean 'budget'"),
        ("budget = 32", "[search] budget", "less than batch = 64"),
        ("budget = 100", "[search] budget", "multiple of 64"),
        ('method = "annealing"', "[search] method", "allowed: 'surrogate', 'gaussian', 'nsga2'"),
        ("batch = 63", "[search] batch", "multiple of [run] seeds = 2"),
        ("agent = 5", "[search] agent", "allowed: 1..4"),
        ('y = "triggers"', "[search] y", "allowed: 'mae', 'mae_true'"),
        ("reference = [1.0]", "[search] reference", "[x, y]"),
        ("axes = {}", "[search] axes", "needs at least one axis"),
        ("axes = { c1 = { low = 5.0 } }", "[search] axes.c1.high", "finite number"),
        ("axes = { cc1 = { low = 1.0, high = 2.0 } }", "[search] axes.cc1", "Did you mean 'c1'"),
        ("axes = { trigger = { low = 0, high = 1 } }", "[search] axes.trigger", "H = 0, inf or"),
    ],
)
def test_bad_search_table_is_refused_naming_the_key(change, key, fragment):
    name = change.split()[0]
    lines = [ln for ln in TINY.splitlines() if not ln.startswith(f"{name} =")]
    if name == "axes":  # replace the [search.axes] table by the inline one
        cut = lines.index("[search.axes]")
        lines = lines[:cut] + lines[cut + 4 :]
    text = "\n".join(lines).replace("[search]\n", f"[search]\n{change}\n")
    with pytest.raises(SearchError) as err:
        parse_search(text, "f.search.toml")
    assert f"f.search.toml: {key}" in str(err.value) and fragment in str(err.value)


def test_search_and_sweep_files_are_told_apart(capsys, tiny_file):
    with pytest.raises(SearchError, match=r"\[grid\]: a search file has \[search\] instead"):
        parse_search(TINY + '\n[grid]\ntrigger = { values = ["FT"] }\n')
    with pytest.raises(SearchError, match=r"\[search\]: missing table"):
        parse_search("[scenario]\nhorizon = 0.2\n")
    with pytest.raises(SweepError, match="run it with masctl search"):
        assert parse_sweep(TINY).n_runs  # a search file given to masctl sweep
    assert main(["sweep", str(tiny_file), "--check"]) == 2
    assert "run it with masctl search" in capsys.readouterr().err
    assert main(["search", str(tiny_file), "--check", "--budget", "100"]) == 2
    assert "--budget: 100 runs is not a whole number of generations" in capsys.readouterr().err
    for devices in ("0", "-1"):  # refused by argparse, as masctl sweep refuses them
        with pytest.raises(SystemExit) as stop:
            main(["search", str(tiny_file), "--check", "--devices", devices])
        assert stop.value.code == 2
        assert (
            f"argument --devices: '{devices}': allowed: an integer >= 1" in capsys.readouterr().err
        )


def test_a_base_value_that_differs_between_agents_needs_a_per_agent_axis():
    text = TINY.replace("[search]\n", "[parameters]\nc1 = [10.0, 15.0, 15.0, 15.0]\n\n[search]\n")
    with pytest.raises(SearchError, match=r"axes.c1: the base value of c1 differs"):
        parse_search(text)


def test_axis_unit_inverts_scale_and_design_values_matches_the_sweep_design():
    sweep = parse_sweep(
        "[random]\nsamples = 16\n[random.axes]\nc1 = { low = 5.0, high = 40.0, log = true }\n"
        "H = { low = 0.0, high = 1.5 }\n'varpi2[2]' = { low = 0.03, high = 0.6 }\n"
    )
    unit = sweep.unit_samples()
    for j, axis in enumerate(sweep.random_axes):
        np.testing.assert_allclose(axis.unit(axis.scale(unit[:, j])), unit[:, j], atol=1e-12)
    design = sweep.design()
    values = np.stack([design.columns[a.key] for a in sweep.random_axes], axis=1)
    again = sweep.design_values(values)
    assert design.batched.keys() == again.batched.keys()
    for name in design.batched:
        np.testing.assert_array_equal(design.batched[name], again.batched[name])


# --- the methods on a problem with a known front --------------------------------------------


def _toy(unit: np.ndarray) -> np.ndarray:
    """A ZDT1-like problem on [0, 1]^4: the front is y = 1 - sqrt(x) (u[1:] = 0)."""
    g = 1.0 + 9.0 * unit[:, 1:].mean(axis=1)
    x = unit[:, 0]
    return np.stack([x + 0.01, g * (1.0 - np.sqrt(x / g)) + 0.01], axis=1)


def _toy_search(method: str, points: int, batch: int, seed: int) -> Archive:
    reference = (1.1, 1.1 * 10.0)
    rng = np.random.default_rng([seed, 0])
    unit = initial_design(batch, 4, rng)
    archive = Archive(unit, _toy(unit), reference)
    for g in range(1, points // batch):
        new = make_method(method).ask(archive, batch, np.random.default_rng([seed, g]))
        assert new.shape == (batch, 4) and np.all((new >= 0) & (new <= 1))
        unit = np.vstack([archive.unit, new])
        archive = Archive(unit, _toy(unit), reference)
    return archive


@pytest.mark.parametrize("method", list(METHODS))
def test_every_method_beats_space_filling_on_a_known_front(method):
    """With 512 points each method's front dominates far more than 512 Sobol points'; the
    ideal hypervolume of this problem is about 10.78."""
    archive = _toy_search(method, 512, 32, seed=1)
    sobol = initial_design(512, 4, np.random.default_rng(1))
    hv = hypervolume(*archive.objectives.T, archive.reference)
    hv_sobol = hypervolume(*_toy(sobol).T, archive.reference)
    assert hv > hv_sobol + 0.3 and hv > 10.5, (hv, hv_sobol)


def test_methods_are_deterministic_and_use_their_generator():
    first, again = _toy_search("surrogate", 128, 32, 1), _toy_search("surrogate", 128, 32, 1)
    np.testing.assert_array_equal(first.unit, again.unit)
    assert not np.array_equal(first.unit, _toy_search("surrogate", 128, 32, 2).unit)


def test_response_surface_recovers_a_log_quadratic_and_greedy_picks_improvements():
    rng = np.random.default_rng(0)
    u = rng.random((200, 3))
    exact = np.exp(np.stack([1 + u[:, 0] - u[:, 1] * u[:, 2], 0.5 * u[:, 0] ** 2 - u[:, 2]], 1))
    model = fit_log_quadratic(u, exact)
    probe = rng.random((50, 3))
    want = np.exp(
        np.stack(
            [1 + probe[:, 0] - probe[:, 1] * probe[:, 2], 0.5 * probe[:, 0] ** 2 - probe[:, 2]], 1
        )
    )
    np.testing.assert_allclose(model(probe), want, rtol=0.02)
    front = np.array([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]])
    candidates = np.array([[5.0, 5.0], [1.5, 2.5], [2.0, 2.0], [0.5, 0.5], [0.6, 0.6]])
    # [0.5, 0.5] adds the most; then [0.6, 0.6] is dominated by it and [1.5, 2.5] adds nothing
    assert greedy_improvement(candidates, front, 3, (4.0, 4.0)) == [3]


# --- a simulated search ---------------------------------------------------------------------


def test_search_writes_every_run_with_its_generation(finished, tiny_file):
    spec = load_search(tiny_file)
    head, rows = read_csv(finished / "results.csv")
    assert head[:4] == ["run", "point", "seed", "generation"]
    assert head[4:7] == ["c1", "varpi2", "H"] and head[-1] == "diverged"
    table = load_results(finished)
    assert len(rows) == 192
    np.testing.assert_array_equal(table["run"], np.arange(192))
    np.testing.assert_array_equal(table["point"], np.arange(192) // 2)
    np.testing.assert_array_equal(table["seed"], 3 + np.arange(192) % 2)
    np.testing.assert_array_equal(table["generation"], np.arange(192) // 64)
    assert (table["c1"][0], table["varpi2"][0], table["H"][0]) == (15.0, 0.15, 0.6)  # base
    for axis in spec.axes:  # every other point inside the box
        assert np.all((table[axis.key][2:] >= axis.low) & (table[axis.key][2:] <= axis.high))
    summary = read_csv(finished / "search.csv")
    assert summary[0] == ["generation", "runs", "points", "diverged", "front", "hypervolume"]
    assert [r[:3] for r in summary[1]] == [
        ["0", "64", "32"],
        ["1", "128", "64"],
        ["2", "192", "96"],
    ]
    assert (finished / "search.png").stat().st_size > 10_000
    manifest = strict_loads((finished / "manifest.json").read_text())
    assert manifest["method"] == "surrogate" and manifest["runs"] == 192
    assert "no gradient steps" in manifest["cost"]


def test_hypervolume_of_search_csv_is_masctl_pareto_s(finished):
    """The same number from the same results, and the reference is 1.1 x point 0's objectives."""
    manifest = strict_loads((finished / "manifest.json").read_text())
    ref = tuple(manifest["reference"])
    table = load_results(finished)
    base = table["point"] == 0
    assert ref == (1.1 * table["triggers_1"][base].mean(), 1.1 * table["mae_1"][base].mean())
    report = run_pareto(finished, agent=1, ref=ref, plot=False)
    hv = [float(row[-1]) for row in read_csv(finished / "search.csv")[1]]
    assert hv[-1] == report.hypervolume > 0 and hv == sorted(hv)
    assert report.points.labels == {"ST": 0}  # the base design is the paper's ST setting
    run_pareto(finished, agent="all", plot=True)  # pareto reads a search directory unchanged


def test_search_is_deterministic_and_its_seed_matters(finished, tiny_file, tmp_path, capsys):
    code = main(["search", str(tiny_file), "--out", str(tmp_path / "again"), "--quiet"])
    out = capsys.readouterr().out
    assert code == 0 and f"masctl pareto {tmp_path / 'again'} --agent 1 --ref" in out
    assert (tmp_path / "again/results.csv").read_bytes() == (finished / "results.csv").read_bytes()
    other = tmp_path / "other.search.toml"
    other.write_text(TINY.replace("seed = 7", "seed = 8"))
    run_search(other, tmp_path / "other", progress=False, plot=False)
    theirs = load_results(tmp_path / "other")
    assert not np.array_equal(theirs["c1"], load_results(finished)["c1"])


def test_killed_search_resumes_to_the_same_bytes(finished, tiny_file, tmp_path):
    out = tmp_path / "killed"
    part = run_search(tiny_file, out, max_generations=1, progress=False, plot=False)
    assert part.results is None and not (out / "results.csv").exists()
    (out / "parts/.gen-000001.csv.123.abc.tmp").write_text("half a generation")  # a kill mid-write
    with pytest.raises(SearchError, match="pass --resume"):
        run_search(tiny_file, out, progress=False)
    rest = run_search(tiny_file, out, resume=True, progress=False, plot=False)
    assert rest.generations_run == 2
    for name in ("results.csv", "search.csv"):
        assert (out / name).read_bytes() == (finished / name).read_bytes()


def test_a_larger_budget_continues_a_finished_search_exactly(finished, tiny_file, tmp_path):
    out = tmp_path / "short"
    run_search(tiny_file, out, budget=128, progress=False, plot=False)
    assert len(load_results(out)["run"]) == 128
    longer = run_search(tiny_file, out, budget=192, resume=True, progress=False, plot=False)
    assert longer.note == "budget 128 -> 192 runs" and longer.generations_run == 1
    assert (out / "results.csv").read_bytes() == (finished / "results.csv").read_bytes()
    again = run_search(tiny_file, out, resume=True, progress=False, plot=False)
    assert again.generations_run == 0 and again.generations_total == 3  # keeps its budget
    with pytest.raises(SearchError, match="192 runs are already spent"):
        run_search(tiny_file, out, budget=64, resume=True, progress=False)
    edited = tmp_path / "edited.search.toml"
    edited.write_text(TINY.replace("seed = 7", "seed = 9"))
    with pytest.raises(SearchError, match=r"another search .*spec\.seed: 7 then, 9 now"):
        run_search(edited, out, resume=True, progress=False)
    commented = tmp_path / "commented.search.toml"  # only a comment and the key order differ
    commented.write_text("# a note\n" + TINY.replace("seed = 7\nagent = 1", "agent = 1\nseed = 7"))
    assert run_search(commented, out, resume=True, progress=False).generations_run == 0
