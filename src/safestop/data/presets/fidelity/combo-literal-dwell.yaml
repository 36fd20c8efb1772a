# Fidelity study cell "combo-literal-dwell" (safestop fidelity; docs/fidelity.md).
# Reading: combination: the literal trajectories and the resume dwell (the check must pass on every
# cycle for 0.5 s, the duration of the resume ramp, before the robot resumes).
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
  constraint_sets: [paper]
