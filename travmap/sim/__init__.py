"""Simulation: procedural walls, the pybullet world, missions, datasets."""
