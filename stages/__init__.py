"""The stages: one function each, a :class:`storage.delta.Store` and a settings dataclass in, a
result record out.  The command line (``ballast/commands``) parses, calls a stage and prints;
the Prefect tasks (``flows/tasks.py``) call the same function and return its record.  Nothing
else reads the store, runs the pipeline and writes back.

Bad input raises :class:`stages.errors.StageInputError` (the command exits 2 with its message, a
flow run ends Failed with it); see docs/design.md.
"""
