"""Perception: the ego's sensor model and one Kalman filter per vehicle (filterpy)."""
