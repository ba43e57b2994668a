"""Spatial queries: :mod:`rulec.runtime.spatial`, which the monitors share with the world."""

from rulec.runtime.spatial import neighbour_slots

__all__ = ["neighbour_slots"]
