"""The command line, `python -m sims`."""
