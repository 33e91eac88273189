"""Targeted mutation testing: apply each mutant of ``tests/mutants.toml`` to a copy of the
repository, run the tests meant to kill it, and report which survive (docs/mutation.md).

    .venv/bin/python tests/mutants.py                 # every mutant, 2 at a time
    .venv/bin/python tests/mutants.py --only trigger  # one module (repeatable)
    .venv/bin/python tests/mutants.py --list          # the mutants and whether they apply
    .venv/bin/python tests/mutants.py --rev main      # mutate the tree of a git revision,
                                                      # with that revision's own tests

A mutant is one exact snippet of one file and its replacement (or a list of versions of the
same code, the first found applied). It is ``stale`` when no snippet is in the file exactly
once, so the list survives code changes and says what to update. Each mutant runs its
module's test files (``[modules.NAME] tests``) plus its own ``tests``, in a copy of the tree
(hard links, the mutated file written anew: the working tree is never edited), with ``-x -n 0``,
the repository's virtual environment and ``PYTHONPATH`` pointing at the copy. A failing test or
a timeout kills the mutant; ``equivalent`` marks one that no test can kill, with the reason (it
still runs: one that is killed is reported killed, its note wrong). Before the mutants, every
test file runs once on the unmutated copy: a file that fails there marks its mutants
``invalid`` instead of killed.

Compiled XLA programs are shared between the runs through JAX's persistent cache (in the work
folder), so a mutant outside the compiled model costs no compilation; ``--no-cache`` turns it
off.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from collections import defaultdict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIST = Path(__file__).with_name("mutants.toml")
SKIP = {".git", ".venv", ".hypothesis", ".pytest_cache", ".mypy_cache", ".ruff_cache", "runs"}


@dataclass
class Mutant:
    id: str
    module: str
    file: str
    original: str | list[str]
    replacement: str | list[str]
    tests: list[str] = field(default_factory=list)
    equivalent: str = ""
    issue: bool = False
    note: str = ""


@dataclass
class Outcome:
    mutant: Mutant
    status: str  # killed, survived, equivalent, stale, invalid, untested
    seconds: float = 0.0
    detail: str = ""


def load(path: Path = LIST) -> tuple[dict[str, list[str]], list[Mutant]]:
    doc = tomllib.loads(path.read_text())
    modules = {name: list(table.get("tests", [])) for name, table in doc["modules"].items()}
    mutants = [Mutant(**entry) for entry in doc["mutant"]]
    seen: set[str] = set()
    for m in mutants:
        if m.id in seen:
            raise SystemExit(f"{path}: mutant id {m.id!r} appears twice")
        if m.module not in modules:
            raise SystemExit(f"{path}: mutant {m.id}: unknown module {m.module!r}")
        seen.add(m.id)
    return modules, mutants


def test_files(m: Mutant, modules: dict[str, list[str]], tree: Path) -> list[str]:
    """The mutant's own tests first (the most direct), then its module's; those in ``tree``."""
    out: list[str] = []
    for t in m.tests + modules[m.module]:
        if t not in out and (tree / t.split("::")[0]).exists():
            out.append(t)
    return out


def alternatives(m: Mutant) -> list[tuple[str, str]]:
    """(original, replacement) pairs: one, or several versions of the same code (the first that
    occurs exactly once in the file is applied)."""
    originals = [m.original] if isinstance(m.original, str) else list(m.original)
    replacements = [m.replacement] if isinstance(m.replacement, str) else list(m.replacement)
    if len(originals) != len(replacements):
        raise SystemExit(f"mutant {m.id}: as many replacements as originals, please")
    return list(zip(originals, replacements))


def snippet(m: Mutant, tree: Path) -> tuple[str, str] | str:
    """The (original, replacement) that applies to ``tree``, or why the mutant is stale."""
    path = tree / m.file
    if not path.exists():
        return f"{m.file} does not exist"
    text = path.read_text()
    counts = []
    for original, replacement in alternatives(m):
        counts.append(text.count(original))
        if counts[-1] == 1:
            return original, replacement
    return f"snippet found {'/'.join(map(str, counts))} times in {m.file}"


def applies(m: Mutant, tree: Path) -> str | None:
    """None if a snippet of the mutant occurs exactly once in its file, else why it is stale."""
    found = snippet(m, tree)
    return found if isinstance(found, str) else None


def copy_tree(src: Path, dst: Path, link: bool) -> None:
    def ignore(folder, names):
        return [n for n in names if n in SKIP or n == "__pycache__"]

    shutil.copytree(src, dst, ignore=ignore, copy_function=os.link if link else shutil.copy2)


def checkout(rev: str, dst: Path) -> None:
    """The tree of a git revision (tracked files only)."""
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", "--format=tar", rev], capture_output=True, check=True
    ).stdout
    dst.mkdir(parents=True)
    subprocess.run(["tar", "-x", "-C", str(dst)], input=archive, check=True)


def working_tree(dst: Path) -> None:
    """Tracked and untracked, not ignored files of the working tree (what `git status` sees)."""
    listed = subprocess.run(
        ["git", "-C", str(ROOT), "ls-files", "-co", "--exclude-standard", "-z"],
        capture_output=True,
        check=True,
    ).stdout.split(b"\0")
    for name in filter(None, listed):
        src = ROOT / name.decode()
        if src.is_file():
            target = dst / name.decode()
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, target)


def run_tests(tree: Path, tests: list[str], timeout: float, env: dict) -> tuple[str, float, str]:
    """``passed``, ``failed`` or ``timeout`` of the tests in ``tree``, the seconds and a tail."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-n", "0", "-p", "no:cacheprovider"]
    cmd += ["-m", "not slow", *tests]
    start = time.perf_counter()
    proc = subprocess.Popen(
        cmd,
        cwd=tree,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        return "timeout", time.perf_counter() - start, f"timed out after {timeout:g} s"
    seconds = time.perf_counter() - start
    lines = [ln for ln in out.splitlines() if ln.strip()]
    failed = [ln for ln in lines if ln.startswith(("FAILED", "ERROR"))]
    tail = (failed or lines[-1:] or [""])[0][:200]
    if proc.returncode == 0:
        return "passed", seconds, tail
    if proc.returncode == 5:  # no tests collected
        return "failed", seconds, "no tests collected"
    return "failed", seconds, tail


def environment(tree: Path, cache: Path | None) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg", PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTEST_ADDOPTS", None)
    if cache is not None:
        env.update(
            JAX_COMPILATION_CACHE_DIR=str(cache),
            JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
            JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="0",
        )
    return env


def mutate(m: Mutant, base: Path, work: Path) -> Path:
    tree = work / f"mutant-{m.id}"
    copy_tree(base, tree, link=True)
    target = tree / m.file
    found = snippet(m, base)
    assert not isinstance(found, str), found  # stale mutants never get here
    text = target.read_text().replace(*found)
    target.unlink()  # a hard link to the base copy: write a new file instead
    target.write_text(text)
    return tree


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", action="append", default=[], metavar="MODULE")
    parser.add_argument("--id", action="append", default=[], metavar="ID", help="one mutant")
    parser.add_argument("--list", action="store_true", help="list the mutants and exit")
    parser.add_argument("--rev", default=None, help="mutate this git revision's tree")
    parser.add_argument("--jobs", type=int, default=2, help="mutants at once (default 2)")
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds per test run")
    parser.add_argument("--no-cache", action="store_true", help="no shared XLA cache")
    parser.add_argument("--json", metavar="FILE", default=None, help="write the outcomes")
    parser.add_argument("--keep", action="store_true", help="keep the work folder")
    parser.add_argument(
        "--no-baseline", action="store_true", help="skip the unmutated run (quick checks)"
    )
    parser.add_argument(
        "--table",
        nargs=2,
        metavar=("BEFORE", "AFTER"),
        help="print the Markdown before/after tables of two --json files and exit",
    )
    args = parser.parse_args(argv)
    if args.table:
        print(markdown(*(json.loads(Path(f).read_text()) for f in args.table)))
        return 0

    modules, mutants = load()
    unknown = set(args.only) - set(modules)
    if unknown:
        parser.error(f"unknown module(s) {sorted(unknown)}; known: {', '.join(modules)}")
    if args.only or args.id:  # the union of the modules and mutants named
        mutants = [m for m in mutants if m.module in args.only or m.id in args.id]

    work = Path(tempfile.mkdtemp(prefix="masctl-mutants-"))
    try:
        base = work / "base"
        if args.rev:
            checkout(args.rev, base)
        else:
            base.mkdir()
            working_tree(base)
        if args.list:
            for m in mutants:
                why = applies(m, base)
                tests = ", ".join(Path(t).name for t in test_files(m, modules, base))
                print(f"{m.module:12} {m.id:40} {'stale: ' + why if why else 'ok':28} {tests}")
            return 0
        outcomes = run_all(mutants, modules, base, work, args)
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    report(outcomes)
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                [
                    {
                        "id": o.mutant.id,
                        "module": o.mutant.module,
                        "issue": o.mutant.issue,
                        "status": o.status,
                        "seconds": round(o.seconds, 1),
                        "detail": o.detail,
                    }
                    for o in outcomes
                ],
                indent=1,
            )
            + "\n"
        )
    return 0


def run_all(mutants, modules, base: Path, work: Path, args) -> list[Outcome]:
    cache = None if args.no_cache else work / "xla-cache"
    outcomes: dict[str, Outcome] = {}
    runnable = []
    for m in mutants:
        why = applies(m, base)
        tests = test_files(m, modules, base)
        if why:
            outcomes[m.id] = Outcome(m, "stale", detail=why)
        elif not tests:
            outcomes[m.id] = Outcome(m, "untested", detail="none of its test files exist")
        else:
            runnable.append((m, tests))

    # The unmutated tree must pass every test file first (this also fills the XLA cache).
    files = sorted({t for _, tests in runnable for t in tests})
    env = environment(base, cache)
    baseline: dict[str, tuple[str, str]] = {t: ("passed", "") for t in files}
    with ThreadPoolExecutor(max(1, args.jobs)) as pool:
        if args.no_baseline:
            files = []
        results = pool.map(lambda t: run_tests(base, [t], args.timeout, env), files)
        for test, (status, seconds, tail) in zip(files, results):
            baseline[test] = (status, tail)
            print(f"baseline  {seconds:6.0f} s  {status:8} {test}", flush=True)

    def one(item) -> Outcome:
        m, tests = item
        failing = [t for t in tests if baseline[t][0] != "passed"]
        if failing:
            return Outcome(m, "invalid", detail=f"fails unmutated: {baseline[failing[0]][1]}")
        tree = mutate(m, base, work)
        try:
            result, seconds, tail = run_tests(tree, tests, args.timeout, environment(tree, cache))
        finally:
            shutil.rmtree(tree, ignore_errors=True)
        if result == "passed":
            status, detail = ("equivalent", m.equivalent) if m.equivalent else ("survived", "")
        else:  # a mutant marked equivalent that a test kills: its note is wrong
            status = "killed"
            detail = ("marked equivalent, but: " if m.equivalent else "") + tail
        out = Outcome(m, status, seconds, detail)
        print(f"{status:10} {seconds:6.0f} s  {m.module:12} {m.id}  {detail}", flush=True)
        return out

    with ThreadPoolExecutor(max(1, args.jobs)) as pool:
        for out in pool.map(one, runnable):
            outcomes[out.mutant.id] = out
    return [outcomes[m.id] for m in mutants]


def report(outcomes: list[Outcome]) -> None:
    print()
    print(f"{'module':12} {'mutant':40} {'status':10} detail")
    for o in outcomes:
        print(f"{o.mutant.module:12} {o.mutant.id:40} {o.status:10} {o.detail[:90]}")
    per: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for o in outcomes:
        per[o.mutant.module][o.status] += 1
        per["total"][o.status] += 1
    print()
    print(
        f"{'module':12} {'mutants':>7} {'killed':>6} {'survived':>8} {'equiv.':>6} "
        f"{'stale':>5} {'other':>5} {'kill rate':>9}"
    )
    for module in [m for m in per if m != "total"] + ["total"]:
        c = per[module]
        tried = sum(c.values())
        live = c["killed"] + c["survived"]
        other = c["invalid"] + c["untested"]
        rate = f"{100 * c['killed'] / live:.0f}%" if live else "-"
        print(
            f"{module:12} {tried:7} {c['killed']:6} {c['survived']:8} {c['equivalent']:6} "
            f"{c['stale']:5} {other:5} {rate:>9}"
        )
    issue = [o for o in outcomes if o.mutant.issue]
    if issue:
        killed = sum(o.status == "killed" for o in issue)
        print(f"\nthe listed bug classes (issue = true): {killed} of {len(issue)} killed")


def _rates(outcomes: list[dict]) -> dict[str, dict[str, int]]:
    per: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for o in outcomes:
        for key in (o["module"], "total"):
            per[key][o["status"]] += 1
    return per


def _cell(c: dict[str, int]) -> str:
    live = c["killed"] + c["survived"]
    return f"{c['killed']}/{live} ({100 * c['killed'] / live:.0f}%)" if live else "-"


def markdown(before: list[dict], after: list[dict]) -> str:
    """Per-module kill rates (killed / non-equivalent) before and after, and the issue's bug
    classes, as Markdown tables."""
    b, a = _rates(before), _rates(after)
    lines = [
        "| module | mutants | equivalent | killed before | killed after | survivors after |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for module in [m for m in a if m != "total"] + ["total"]:
        ca, cb = a[module], b.get(module, defaultdict(int))
        lines.append(
            f"| {module} | {sum(ca.values())} | {ca['equivalent']} | {_cell(cb)} | {_cell(ca)} "
            f"| {ca['survived']} |"
        )
    status = {o["id"]: o["status"] for o in before}
    lines += ["", "| bug class (mutant) | module | before | after |", "|---|---|---|---|"]
    for o in after:
        if o["issue"]:
            lines.append(
                f"| `{o['id']}` | {o['module']} | {status.get(o['id'], '-')} | {o['status']} |"
            )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
