"""The search methods, each a stateless ``ask(archive, n, rng)`` (`base.Method`): the default
``surrogate`` (front perturbations screened by a response surface), ``gaussian`` (the same
perturbations unscreened) and ``nsga2``. docs/search.md compares them."""

from masctl.base.registry import Registry
from masctl.experiments.search.methods.base import Archive, Method, initial_design
from masctl.experiments.search.methods.gaussian import Gaussian
from masctl.experiments.search.methods.nsga2 import NSGA2
from masctl.experiments.search.methods.surrogate import Surrogate

#: Method name -> class, the default first.
METHODS: Registry[type] = Registry("method", [(m.name, m) for m in (Surrogate, Gaussian, NSGA2)])


def make_method(name: str) -> Method:
    """An instance of the method called ``name`` (one of `METHODS`)."""
    return METHODS.get(name)()


__all__ = ["Archive", "Method", "initial_design", "METHODS", "make_method"]
