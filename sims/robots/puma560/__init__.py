"""The PUMA560's first three joints: parameters, closed-form dynamics and its generator,
the numeric model, the Eq. (45) friction and disturbance."""
