"""Test setup: masctl's CPU settings are applied before JAX starts (2 CPU devices here).

The command line's persistent compilation cache is off in tests (the CLI tests run `main`
in-process, which would otherwise write to ~/.cache); `test_cli.py` turns it on for its own
subprocesses.
"""

import os

os.environ["MASCTL_CACHE_DIR"] = "off"

import masctl  # noqa: E402

masctl.configure_cpu()
