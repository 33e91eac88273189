"""The plant registry: the strict-feedback plants a scenario may name (`masctl.Scenario.plant`).

The shipped ones are ``paper`` (the default, docs/model.md §1.2) and ``manipulator`` (a
single-link robot arm); plug-ins (`masctl.plugins`) add theirs with `register`.
"""

from __future__ import annotations

from masctl.config import ConfigError
from masctl.plants.base import Plant
from masctl.plants.manipulator import MANIPULATOR
from masctl.plants.paper import PAPER
from masctl.registry import Registry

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
    """Refuse, naming what is missing, an object that is not a usable plant."""
    from masctl.mechanisms import ProtocolError

    where = f"{source}: " if source else ""
    name = getattr(plant, "name", plant)
    if not isinstance(plant, Plant):
        raise ProtocolError(f"{where}plant {name!r}: not a masctl.plants.Plant (subclass it)")
    if not isinstance(plant.name, str) or not plant.name.isidentifier():
        raise ProtocolError(f"{where}plant {name!r}: missing 'name' (a Python identifier)")
    if plant.name in REGISTRY:
        raise ProtocolError(f"{where}plant {name!r}: the name is already registered")
    if not isinstance(plant.label, str) or not plant.label:
        raise ProtocolError(f"{where}plant {name!r}: missing 'label' (a short description)")
    if type(plant).nonlinearity is Plant.nonlinearity:
        raise ProtocolError(f"{where}plant {name!r}: missing 'nonlinearity(self, iota) -> list'")


def register(plant: Plant, source: str = "") -> Plant:
    """Add ``plant`` to the registry; returns it."""
    return REGISTRY.register(plant.name, plant, source)


def unregister(name: str) -> None:
    """Remove a plug-in's plant (tests)."""
    REGISTRY.unregister(name)


__all__ = ["Plant", "ConfigError", "names", "get", "check", "register", "unregister"]
