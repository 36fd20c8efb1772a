# Fidelity study cell "combo-literal-franka-dwell" (safestop fidelity; docs/fidelity.md).
# Reading: combination: the literal trajectories, the Panda's joint acceleration limits and the
# resume dwell of 0.5 s.
trajectory:
  sampler: literal
supervisor:
  resume_dwell: 0.5
simulation:
  # t_s / t_s,opt is not a Table 1 figure: the time-optimal reference is skipped (half the CPU time).
  optimal_reference_every: 0
study:
  n_simulations: 30
  approaches: [path_consistent, quintic]
  constraint_sets: [franka]
