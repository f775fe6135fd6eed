"""Adhesion: the score of the paper (eq. 1, eq. 4), the physics model, learned models, the tracker."""
