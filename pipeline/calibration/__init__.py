"""Objectives, sensitivity, calibration and identifiability of the passage models."""
