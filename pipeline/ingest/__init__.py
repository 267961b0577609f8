"""Readers, one per field format, that turn files into SI signals with UTC-ns times and keep
every raw value next to its converted one; and the QA checks on what they read."""
