"""The commands in README.md and docs/*.md still run as written: every ``masctl`` line of a
```bash block parses with today's command line and names files that exist; the cheap ones run
(``simulate`` at a short horizon, ``sweep --check``). Blocks marked ```console are examples of
long or cluster jobs and are only parsed."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from masctl import cli

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: Short horizon the runnable commands are shortened to (the commands' own flags stay).
HORIZON = "0.05"


def _blocks(page: Path, languages: tuple[str, ...]) -> list[str]:
    text = page.read_text()
    pattern = r"^```(" + "|".join(languages) + r")\n(.*?)^```"
    return [m.group(2) for m in re.finditer(pattern, text, flags=re.S | re.M)]


def _commands(page: Path, languages: tuple[str, ...]) -> list[list[str]]:
    """``masctl`` invocations of the page's blocks, as argument lists (comments dropped, line
    continuations joined, ``&&`` / ``;`` / ``&`` split)."""
    out = []
    for block in _blocks(page, languages):
        text = block.replace("\\\n", " ")
        for line in text.splitlines():
            if "[" in line.split("#")[0]:  # a usage synopsis, not a command
                continue
            words = [
                "0" if w.startswith("$") and w[1:].isidentifier() else w
                for w in shlex.split(line, comments=True)
            ]
            command: list[str] = []
            for word in words + [";"]:
                if word in ("&&", ";", "&", "|", "||"):
                    if command[:1] == ["masctl"]:
                        out.append(command[1:])
                    elif command[:1] and command[0].endswith("/masctl"):
                        out.append(command[1:])
                    command = []
                else:
                    command.append(word)
    return out


BASH = [(page.name, argv) for page in PAGES for argv in _commands(page, ("bash",))]
CONSOLE = [(page.name, argv) for page in PAGES for argv in _commands(page, ("console", "sh"))]


def _id(case) -> str:
    page, argv = case
    return f"{page}: masctl {' '.join(argv)}"


def test_the_pages_have_commands():
    assert any(page == "README.md" for page, _ in BASH)
    assert len(BASH) >= 8


@pytest.mark.parametrize("page,argv", BASH + CONSOLE, ids=[_id(c) for c in BASH + CONSOLE])
def test_every_documented_command_parses_and_names_existing_files(page, argv):
    parser = cli.build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit:  # argparse refused it
        pytest.fail(f"{page}: masctl {' '.join(argv)}: refused by the parser ({exit.code})")
    given = getattr(args, "file", None)
    if given and not str(given).startswith(("$", "FILE")):
        assert (ROOT / given).is_file(), f"{page}: masctl {' '.join(argv)}: no file {given}"


def runnable(argv: list[str]) -> list[str] | None:
    """The argument list a test runs for a documented command, or None for commands left to
    their own tests: ``simulate`` (without ``--plot``, which tests/test_plots.py covers) at a
    short horizon, and ``sweep --check``."""
    if argv[:1] == ["simulate"] and "--plot" not in argv:
        argv = list(argv)
        if "--horizon" in argv:
            argv[argv.index("--horizon") + 1] = HORIZON
        else:
            argv += ["--horizon", HORIZON]
        return argv
    if argv[:1] == ["sweep"] and "--check" in argv:
        return argv
    return None


#: The runnable commands; tests/test_cli.py runs them beside its own short simulations, which
#: compile the same program.
RUNNABLE = [(page, r) for page, argv in BASH if (r := runnable(argv)) is not None]
RUNNABLE_IDS = [_id(c) for c in RUNNABLE]


def test_some_documented_commands_are_runnable():
    assert any(argv[0] == "simulate" for _, argv in RUNNABLE)
