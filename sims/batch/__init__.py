"""The batch kernel: thousands of runs of one controller and case stepped in lockstep, the
runs the vector axis (docs/batch.md).

- `sims.batch.runner`: `run_many(configs)` groups configs into batches (`batch_key`) and
  returns each run's status, metrics and final state (`BatchRun`);
- `sims.batch.kernel`: the compiled loop (`advance`), on `sims.batch.vector_laws` and the
  vector math of `sims.batch.vector_math`; `sims.batch.kernel_libm`, generated from it
  (`python -m sims.batch.generate`), is the same loop on the scalar kernel's libm functions;
- `sims.batch.arm_runner` / `sims.batch.arm_kernel`: the same for every other robot, n
  joints (`run_many_arm`; the arm kernel's bits with `math="libm"`).

The Monte Carlo, `sweep --kernel batch` and tuning's search run on it, on every robot
(`sims.study.sweep.run_configs(kernel="batch")`; `runner.run_batch` hands the PUMA560's
batches to its closed-form kernel and the others' to the n-joint one); single runs, sweeps
by default and the dashboard's nominal runs keep the scalar kernel
(`sims.simulation.simulate`), which records samples and gives `sims run`'s bits.
"""
