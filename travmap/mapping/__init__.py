"""Mapping: the elevation map, pose smoothing, registration."""
