"""hil_plant.models."""
