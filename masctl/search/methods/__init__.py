"""The search methods, each a stateless ``ask(archive, n, rng)`` (`base.Method`): the default
``surrogate`` (front perturbations screened by a response surface), ``gaussian`` (the same
perturbations unscreened) and ``nsga2``. docs/search.md compares them."""

from masctl.registry import Registry
from masctl.search.methods.base import Archive, Method, initial_design
from masctl.search.methods.gaussian import Gaussian
from masctl.search.methods.nsga2 import NSGA2
from masctl.search.methods.surrogate import Surrogate

#: Method name -> class, the default first.
METHODS: Registry[type] = Registry("method", [(m.name, m) for m in (Surrogate, Gaussian, NSGA2)])


def make_method(name: str) -> Method:
    """An instance of the method called ``name`` (one of `METHODS`)."""
    return METHODS.get(name)()


__all__ = ["Archive", "Method", "initial_design", "METHODS", "make_method"]
