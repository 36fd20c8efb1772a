# Fidelity study cell "sampler-torque" (safestop fidelity; docs/fidelity.md).
# Reading: nominal trajectories: only the limits the paper names. "without violating the joint
# torque limits" (Sect. 3) and the bench of Fig. 1b; no joint speed test
trajectory:
  sampler: torque
simulation:
  # t_s / t_s,opt is not a Table 1 figure: the time-optimal reference is skipped (half the CPU time).
  optimal_reference_every: 0
study:
  n_simulations: 30
  approaches: [path_consistent, quintic]
  constraint_sets: [paper]
