"""Robot models: one folder per robot."""
