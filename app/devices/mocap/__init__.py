"""Motion capture: the person's and the robot's foreheads, posted to a session (Mitsunaga 2008)."""
