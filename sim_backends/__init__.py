"""Simulation backends: MuJoCo plants, emulated CAN drives."""
