"""The plant registry: the strict-feedback plants a scenario may name (`masctl.Scenario.plant`).

The shipped ones are ``paper`` (the default, docs/model.md §1.2) and ``manipulator`` (a
single-link robot arm); plug-ins (`masctl.plugins`) add theirs with `register`.
"""

from __future__ import annotations

from masctl.base.config import ConfigError
from masctl.base.registry import Registry, check_entry
from masctl.plants.base import Plant
from masctl.plants.manipulator import MANIPULATOR
from masctl.plants.paper import PAPER

#: The plants by name, the default first.
REGISTRY: Registry[Plant] = Registry(
    "plant",
    [(p.name, p) for p in (PAPER, MANIPULATOR)],
    check=lambda plant, source: check_protocol(plant, source),
)


def names() -> tuple[str, ...]:
    """Every registered plant's name, the default first."""
    return REGISTRY.names()


def get(name: str) -> Plant:
    """The plant ``name``; a `KeyError` for an unknown one (`check` names it for users)."""
    return REGISTRY.get(name)


def check(name: object, n_states: int) -> str | None:
    """Why a scenario's ``plant`` is refused (None: accepted)."""
    if name not in REGISTRY:
        return REGISTRY.unknown(name, "plant =")
    states = REGISTRY.get(name).states
    if states is not None and n_states not in states:
        shown = " or ".join(str(k) for k in states)
        return f"plant = {name!r} is defined for n = {shown} states, not {n_states}"
    return None


def check_protocol(plant: object, source: str = "") -> None:
    """Refuse, naming what is missing, an object that is not a usable plant: its metadata, then
    its nonlinearity by abstract evaluation (`masctl.mechanisms.shapes.check_plant`), in the
    registry's one check (`masctl.base.registry.check_entry`)."""
    from masctl.mechanisms.shapes import check_plant

    check_entry("plant", plant, source, _check_metadata, check_plant)


def _check_metadata(plant: object, fail) -> None:
    if not isinstance(plant, Plant):
        fail("not a masctl.plants.Plant (subclass it)")
    assert isinstance(plant, Plant)
    REGISTRY.check_new_name(plant.name, fail, "my_plant")
    if not isinstance(plant.label, str) or not plant.label:
        fail("missing 'label' (a short description)")
    if type(plant).nonlinearity is Plant.nonlinearity:
        fail("missing 'nonlinearity(self, iota) -> list'")
    states = plant.states
    if states is not None and (
        not isinstance(states, tuple)
        or not states
        or not all(isinstance(k, int) and not isinstance(k, bool) and k >= 2 for k in states)
    ):
        fail(f"states = {states!r}; expected None (any n >= 2) or a tuple of integers >= 2")


def register(plant: Plant, source: str = "") -> Plant:
    """Add ``plant`` to the registry; returns it."""
    return REGISTRY.register(plant, source)


def unregister(name: str) -> None:
    """Remove a plug-in's plant (tests)."""
    REGISTRY.unregister(name)


__all__ = ["Plant", "ConfigError", "names", "get", "check", "register", "unregister"]
