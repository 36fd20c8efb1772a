# Fidelity study cell "resume-dwell" (safestop fidelity; docs/fidelity.md).
# Reading: resume rule (not stated): resume only after the check has passed on every cycle for the
# duration of the resume ramp (0.5 s)
supervisor:
  resume_dwell: 0.5
simulation:
  # t_s / t_s,opt is not a Table 1 figure: the time-optimal reference is skipped (half the CPU time).
  optimal_reference_every: 0
study:
  n_simulations: 30
  approaches: [path_consistent, quintic]
  constraint_sets: [paper]
