# Fidelity study cell "resume-hysteresis" (safestop fidelity; docs/fidelity.md).
# Reading: resume rule (not stated): resume only when the check clears by one more xi (0.02 m),
# the paper's own error margin of eq. (1)
supervisor:
  resume_hysteresis: 0.02
simulation:
  # t_s / t_s,opt is not a Table 1 figure: the time-optimal reference is skipped (half the CPU time).
  optimal_reference_every: 0
study:
  n_simulations: 30
  approaches: [path_consistent, quintic]
  constraint_sets: [paper]
