"""Synthetic campaigns in the real file formats (the demo and the hidden-effect tests)."""
