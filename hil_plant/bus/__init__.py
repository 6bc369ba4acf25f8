"""hil_plant.bus."""
