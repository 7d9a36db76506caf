"""Declarative configuration: robot descriptions, task stacks, scenarios."""

from wbc.config.loader import load_model, load_yaml

__all__ = ["load_model", "load_yaml"]
