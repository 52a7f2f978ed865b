"""Evaluations of finished runs: the HTML report, prediction quality, outcomes per mode, selection accuracy."""
