"""One module per group of ``ballast`` subcommands."""
