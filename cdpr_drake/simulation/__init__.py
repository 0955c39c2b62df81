"""Simulating a diagram to an outcome: the run directory, the one run harness,
and the E-type, tracking and plant-demo runs."""
