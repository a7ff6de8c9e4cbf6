"""Many runs: sweeps and Monte Carlo on Dask, robustness tables, gain tuning."""
