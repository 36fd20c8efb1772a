# Fidelity study cell "tool-hand" (safestop fidelity; docs/fidelity.md).
# Reading: robot: "the 7-DOF Panda arm" with the Franka Hand mounted (0.73 kg estimate of the
# reference model), as a Panda usually is
robot:
  hand_inertia: true
simulation:
  # t_s / t_s,opt is not a Table 1 figure: the time-optimal reference is skipped (half the CPU time).
  optimal_reference_every: 0
study:
  n_simulations: 30
  approaches: [path_consistent, quintic]
  constraint_sets: [paper]
