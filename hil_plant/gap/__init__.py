"""hil_plant.gap."""
