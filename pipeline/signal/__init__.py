"""Passage records from the lasers: baseline, bending and twist, window, noise."""
