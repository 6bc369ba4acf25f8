"""hil_plant.runtime."""
