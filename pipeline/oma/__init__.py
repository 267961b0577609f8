"""Operational modal analysis: covariance-driven stochastic subspace identification."""
