"""Data formats: the campaign manifest, the model-version file, Arrow schemas of every table."""
