# Fidelity study cell "weights-w1-above-w0" (safestop fidelity; docs/fidelity.md).
# Reading: weights: w1 > w0 (here 2 w0; any w1 > w0 gives the same optimum of (5), which stays at
# t_s,prev when t_s,prev is feasible)
stop:
  w1: 2.0
simulation:
  # t_s / t_s,opt is not a Table 1 figure: the time-optimal reference is skipped (half the CPU time).
  optimal_reference_every: 0
study:
  # 10 seeds, not 30: every simulation stops at t = 0 and never resumes (t_s stays at t_s,prev =
  # t_max, so S_h = v_h (t_r + t_max) = 3.2 m), and each costs the full 120 s cap.
  n_simulations: 10
  approaches: [path_consistent, quintic]
  constraint_sets: [paper]
