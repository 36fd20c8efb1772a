# Fidelity study cell "sampler-literal" (safestop fidelity; docs/fidelity.md).
# Reading: nominal trajectories, the literal text: "five random points in the joint space" (Sect.
# 4), uniform within the joint position limits, no speed, torque or bench test
trajectory:
  sampler: literal
simulation:
  # t_s / t_s,opt is not a Table 1 figure: the time-optimal reference is skipped (half the CPU time).
  optimal_reference_every: 0
study:
  n_simulations: 30
  approaches: [path_consistent, quintic]
  constraint_sets: [paper]
