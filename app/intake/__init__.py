"""Personality intake: instruments that tell the robot whether a patient is an extrovert."""
