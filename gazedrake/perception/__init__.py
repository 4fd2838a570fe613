"""Perception: detection, triangulation, observation model and visual memory."""
