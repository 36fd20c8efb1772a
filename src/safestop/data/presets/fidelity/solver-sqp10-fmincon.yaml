# Fidelity study cell "solver-sqp10-fmincon" (safestop fidelity; docs/fidelity.md).
# Reading: solver in the loop: the same SQP-10, its answer taken as it comes, as fmincon returns
# its last iterate
stop:
  solver: sqp10_fmincon
simulation:
  # t_s / t_s,opt is not a Table 1 figure: the time-optimal reference is skipped (half the CPU time).
  optimal_reference_every: 0
study:
  n_simulations: 30
  approaches: [path_consistent, quintic]
  constraint_sets: [paper]
