"""Test setup: masctl is imported first so that it configures the CPU devices (2 here)."""

import masctl  # noqa: F401  (sets XLA_FLAGS before JAX starts)
