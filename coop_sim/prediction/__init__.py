"""Prediction: situation motifs, the predictor conditioned on the ego's behaviour, human injections and the foresight stage (sensor -> tracks -> prediction)."""
