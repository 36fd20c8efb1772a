# Fidelity study cell "combo-literal-fmincon" (safestop fidelity; docs/fidelity.md).
# Reading: combination: the literal trajectories and SQP-10 as fmincon (the preset paper-literal,
# at 30 seeds)
trajectory:
  sampler: literal
stop:
  solver: sqp10_fmincon
simulation:
  # t_s / t_s,opt is not a Table 1 figure: the time-optimal reference is skipped (half the CPU time).
  optimal_reference_every: 0
study:
  n_simulations: 30
  approaches: [path_consistent, quintic]
  constraint_sets: [paper]
