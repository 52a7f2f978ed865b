"""The co-simulation loop: one step of simulation -> perception -> prediction -> planning -> actuation -> observers."""
