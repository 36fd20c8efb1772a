# Fidelity study cell "combo-fmincon-weights-equal" (safestop fidelity; docs/fidelity.md).
# Reading: weights: "w0 and w1 are positive weights" (Sect. 3), read as equal, w1 = w0 = 1, with
# the solver the paper used, SQP-10 as fmincon. With w1 = w0 every t_s between the smallest
# feasible one and t_s,prev is optimal; the exact solver takes the smallest (so with it this
# reading is the default cell), an SQP started at t_s,prev sees a flat objective.
stop:
  w1: 1.0
  solver: sqp10_fmincon
simulation:
  # t_s / t_s,opt is not a Table 1 figure: the time-optimal reference is skipped (half the CPU time).
  optimal_reference_every: 0
study:
  n_simulations: 30
  approaches: [path_consistent, quintic]
  constraint_sets: [paper]
