# Fidelity study cell "solver-sqp10" (safestop fidelity; docs/fidelity.md).
# Reading: solver in the loop: "fmincon, choosing the sequential quadratic programming algorithm,
# and limiting to 10 the number of iterations" (Sect. 4); an infeasible answer becomes t_max
# (DEFAULTS.md)
stop:
  solver: sqp10
simulation:
  # t_s / t_s,opt is not a Table 1 figure: the time-optimal reference is skipped (half the CPU time).
  optimal_reference_every: 0
study:
  n_simulations: 30
  approaches: [path_consistent, quintic]
  constraint_sets: [paper]
