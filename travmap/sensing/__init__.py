"""Sensing: camera model, depth to points, stereo matching, per-pixel noise."""
