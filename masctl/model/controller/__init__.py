"""The controller of every agent (docs/model.md §3): it sees measurements π only, never the
plant ι."""

from masctl.model.controller import backstepping, filter, observer, rbf

__all__ = ["backstepping", "filter", "observer", "rbf"]
