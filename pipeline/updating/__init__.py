"""Deterministic updating of the equivalent Euler-Bernoulli beam."""
