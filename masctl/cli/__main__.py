"""``python -m masctl.cli``: the command line."""

from masctl.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
