"""What every tab runs on: the CPU's turns (`fair_share`), a tab's latest-wins simulation
worker on its one-slot mailbox, its background jobs and the `Panel` interface they serve,
the shared cache of first runs, the dashboard's limits, and every private viser part we
use (`viser_compat`). Imports only `sims`.
"""
