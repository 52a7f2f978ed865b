"""Scenarios: the resolved model (frozen specs), the TOML reader with variants and overrides, the SUMO networks."""
