"""hil_plant.faults."""
