"""Plant registry: plant name -> (module, attribute), imported lazily like python-can's backends."""

from __future__ import annotations

import importlib

from hil_plant.models.base import PlantModel

PLANTS: dict[str, tuple[str, str]] = {
    "hst": ("hil_plant.models.hst_plant", "HST"),
    "cylinder": ("hil_plant.models.cylinder_plant", "CYLINDER"),
}


def get_plant(name: str) -> PlantModel:
    """The plant model registered under ``name``; KeyError names the known plants."""
    try:
        module_name, attribute = PLANTS[name]
    except KeyError:
        raise KeyError(f"unknown plant {name!r}; known: {', '.join(sorted(PLANTS))}") from None
    model = getattr(importlib.import_module(module_name), attribute)
    assert isinstance(model, PlantModel)
    return model
