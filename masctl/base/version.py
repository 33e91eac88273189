"""masctl's version, read from its one source (pyproject.toml), never written in the package."""

from __future__ import annotations


def _version() -> str:
    """The version of pyproject.toml, its one source: the installed distribution's metadata,
    or in a source tree that is not installed, the ``[project]`` table of its pyproject.toml."""
    from importlib import metadata

    try:
        return metadata.version("masctl")
    except metadata.PackageNotFoundError:
        import tomllib
        from pathlib import Path

        try:
            with open(Path(__file__).resolve().parents[2] / "pyproject.toml", "rb") as f:
                return str(tomllib.load(f)["project"]["version"])
        except (OSError, ValueError, KeyError):
            return "unknown"


__version__ = _version()
