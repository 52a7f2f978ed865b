"""Perception: the ego's sensor model and one Kalman filter per vehicle (batched; checked against filterpy's)."""
