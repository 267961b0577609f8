"""One structure over the years: what changed between campaigns (docs/monitoring.md).

Pure functions over per-campaign estimates (modes, the beam and its supports, with standard
deviations): :mod:`.estimates` builds them, :mod:`.trend` separates a temperature trend from
steps, :mod:`.compare` tests each parameter's change between two campaigns and names it in the
effect library's vocabulary. Never imports the store, Prefect or the CLI.
"""
