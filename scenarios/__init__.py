"""Scenario families as TOML data (``*.toml``), read by :mod:`impactbench.registry`."""
