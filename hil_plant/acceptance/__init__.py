"""hil_plant.acceptance."""
