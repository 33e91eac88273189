"""The ``masctl`` command line: one subcommand per module in `masctl.cli`.

Building the parser imports no JAX (the command modules import the model inside their ``main``),
so ``masctl --help`` and ``masctl CMD --help`` return at once; `NO_JAX` commands never start it.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import sys

from masctl.base.errors import MasctlError

#: Subcommands, each a module of masctl.cli with ``register(subparsers)``.
COMMANDS = ("simulate", "scenario", "sweep", "pareto", "search", "tune", "reproduce", "bench")

#: Subcommands run without the persistent compilation cache: ``bench`` reports compile time.
UNCACHED = ("bench",)

#: Subcommands that compute nothing with JAX: no CPU settings and no compilation cache for them.
NO_JAX = ("pareto",)


class Parser(argparse.ArgumentParser):
    """argparse's parser with a refusal of one line (exit status 2), as every other refusal of
    masctl: what is wrong and where the help is, not the usage block."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="masctl",
        description="Batched simulator of event-triggered, fault-tolerant bipartite consensus "
        "(see README.md and docs/). Run 'masctl COMMAND --help' for each command.",
        epilog="Compiled programs are cached on disk (every command but bench), so a shape is "
        "compiled once across invocations: in $MASCTL_CACHE_DIR, else "
        "$JAX_COMPILATION_CACHE_DIR, else ~/.cache/masctl/xla; MASCTL_CACHE_DIR=off keeps "
        "masctl from turning it on.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"masctl.cli.{name}")
        except ModuleNotFoundError as err:
            if err.name != f"masctl.cli.{name}":
                raise
            continue  # a command whose module is not installed in this build
        module.register(sub)
    for command in sub.choices.values():
        add_output_arguments(command)
        add_limit_arguments(command)
        add_plugin_argument(command)
    add_plugin_argument(parser)
    return parser


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    """--quiet (every command; `masctl.cli.common.add_quiet_argument`)."""
    from masctl.cli.common import add_quiet_argument

    add_quiet_argument(parser)


def _figure_options(args: argparse.Namespace) -> dict | None:
    """Apply --format / --dpi (commands that write figures); returns the previous options."""
    if getattr(args, "format", None) is None and getattr(args, "dpi", None) is None:
        return None
    from masctl.analysis.plots.canvas import set_figure_options

    return set_figure_options(format=args.format, dpi=args.dpi)


def add_plugin_argument(parser: argparse.ArgumentParser) -> None:
    """--plugin FILE.py (every command, repeatable; loaded before the parser is built)."""
    parser.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="FILE.py",
        help="load a plug-in file that registers trigger mechanisms or plants "
        "(repeatable; docs/extending.md)",
    )


def _entry_points() -> bool:
    """Whether an installed package declares masctl plug-ins (`masctl.plugins.ENTRY_POINT_GROUP`,
    looked up without importing the registries)."""
    from importlib.metadata import entry_points

    return bool(entry_points(group="masctl.plugins"))


def plugin_files(argv: list[str]) -> list[str]:
    """The --plugin files of a command line, wherever they are given."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--plugin", action="append", default=[])
    return pre.parse_known_args(argv)[0].plugin


def add_limit_arguments(parser: argparse.ArgumentParser) -> None:
    """--max-steps and --memory-limit (every command; `masctl.engine.limits`)."""
    from masctl.cli.common import argument_type, positive_int
    from masctl.engine.limits import DEFAULT_MAX_STEPS, parse_size

    group = parser.add_argument_group("resource limits (checked before any work)")
    group.add_argument(
        "--max-steps",
        type=positive_int,
        default=None,
        metavar="N",
        help=f"allow runs of up to N steps (default {DEFAULT_MAX_STEPS:,})",
    )
    group.add_argument(
        "--memory-limit",
        type=argument_type(parse_size),
        default=None,
        metavar="SIZE",
        help="memory a command may plan to use, e.g. 64G (default: what the machine has available)",
    )


#: errno values that mean a failure during work rather than a place that cannot be used.
DURING_WORK = (errno.ENOSPC, errno.EIO, errno.EDQUOT)


def os_error_text(err: OSError) -> str:
    """One line for an OSError: the path, the reason and what to do."""
    path = err.filename or "a file"
    if err.filename2:
        path = f"{path} -> {err.filename2}"
    reason = err.strerror or str(err)
    if err.errno in DURING_WORK:
        hint = "free space (or fix the device), then run the command again (with --resume)"
    elif err.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        hint = "choose a writable place (e.g. another --out), or fix its permissions"
    elif err.errno in (errno.ENOTDIR, errno.EISDIR, errno.EEXIST):
        hint = "a file stands where a folder is expected (or the reverse): move it"
    elif err.errno == errno.ENOENT:
        hint = "check the path (a missing folder, or a dangling link)"
    else:
        hint = "check the path and try again"
    return f"{path}: {reason}; {hint}"


#: The exit status after the reader of stdout went away (``masctl simulate | head -1``): the
#: shell's status of a process ended by SIGPIPE, as Unix tools end.
CLOSED_PIPE = 128 + 13


def closed_pipe() -> int:
    """End quietly when the reader of stdout has gone: stdout is pointed at the null device,
    so that the interpreter's last flush writes nothing and prints no error."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # no file descriptor (a captured stdout): nothing to flush
        pass
    return CLOSED_PIPE


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    if command not in NO_JAX:
        from masctl.base.cpu import configure_cpu

        configure_cpu()  # before anything starts JAX's backend (docs/performance.md)
    files = plugin_files(argv)
    if files or _entry_points():  # the registries: only when a plug-in is asked for
        from masctl import plugins

        if "-h" in argv or "--help" in argv:  # names only: help starts no JAX
            from masctl.mechanisms.shapes import defer_to_run

            defer_to_run()
        try:  # before the parser: --trigger's names and help include the plug-ins'
            plugins.load_entry_points()
            for path in files:
                plugins.load_file(path)
        except MasctlError as err:
            print(f"masctl: error: {err}", file=sys.stderr)
            return 2
    parser = build_parser()
    args = parser.parse_args(argv)
    from masctl.engine.limits import set_limits
    from masctl.files.store.folder import WorkError

    if args.command not in UNCACHED + NO_JAX:
        from masctl.base.compilation_cache import enable_compilation_cache

        enable_compilation_cache()
    previous = set_limits(max_steps=args.max_steps, memory_limit=args.memory_limit)
    figures = _figure_options(args)
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # here, so that a closed pipe is seen while it can be handled
        return code
    except BrokenPipeError:
        return closed_pipe()
    except WorkError as err:  # the file system failed during work; what was done is kept
        print(f"masctl {args.command}: error: {err}", file=sys.stderr)
        return 1
    except MasctlError as err:  # every refusal of input: one line
        print(f"masctl {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:  # one line, no traceback (a sweep says what it kept)
        print(f"masctl {args.command}: {str(err) or 'interrupted'}", file=sys.stderr)
        return 130
    except OSError as err:  # one line naming the path, never a traceback
        print(f"masctl {args.command}: error: {os_error_text(err)}", file=sys.stderr)
        return 1 if err.errno in DURING_WORK else 2
    finally:
        set_limits(**previous)
        if figures is not None:
            from masctl.analysis.plots.canvas import set_figure_options

            set_figure_options(**figures)


if __name__ == "__main__":
    sys.exit(main())
