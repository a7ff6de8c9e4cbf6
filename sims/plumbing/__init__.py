"""What the compiled kernels are built on: `vector3` (tuple algebra that allocates nothing),
`kernel_cache` (numba's on-disk cache keyed on every source a kernel compiles in) and
`compile_wait` (the gate runs wait at while a child process compiles the kernel).
Imports nothing of `sims`: every layer may use it.
"""
