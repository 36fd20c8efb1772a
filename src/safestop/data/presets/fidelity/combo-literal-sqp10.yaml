# Fidelity study cell "combo-literal-sqp10" (safestop fidelity; docs/fidelity.md).
# Reading: combination: the literal trajectories and SQP-10 with the t_max fallback
trajectory:
  sampler: literal
stop:
  solver: sqp10
simulation:
  # t_s / t_s,opt is not a Table 1 figure: the time-optimal reference is skipped (half the CPU time).
  optimal_reference_every: 0
study:
  n_simulations: 30
  approaches: [path_consistent, quintic]
  constraint_sets: [paper]
