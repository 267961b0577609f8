"""Unit-free numerical kernels and the physical model of the train-track-bridge system.

Everything here is in SI units: metres, seconds, kilograms, newtons.
"""
