"""Devices that talk to the clinic server: the OHAUS Scout Pro balance, its bridge and simulator."""
