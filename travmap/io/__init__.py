"""Input and output: files written atomically, logs, rasters, model and map files."""
