"""Benchmarks of the kernel and the sweep engine (`python -m sims bench`)."""
