"""hil_plant.solver."""
