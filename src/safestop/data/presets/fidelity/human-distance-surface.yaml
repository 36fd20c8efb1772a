# Fidelity study cell "human-distance-surface" (safestop fidelity; docs/fidelity.md).
# Reading: "a linear path of length 2 m, and distant 0.50 m from the robot base" (Sect. 4) read as
# the distance from the robot base to the person (the surface of the chest SSL, r_h = 0.20 m),
# not to the body axis: the person's axis walks at x = 0.70 m.
human:
  x_path: 0.7
simulation:
  # t_s / t_s,opt is not a Table 1 figure: the time-optimal reference is skipped (half the CPU time).
  optimal_reference_every: 0
study:
  n_simulations: 30
  approaches: [path_consistent, quintic]
  constraint_sets: [paper]
