"""Devices that talk to the clinic server: shared plumbing, the scale, the robot, the loop."""
