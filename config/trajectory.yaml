# /trajectory_generator: the paper's phi_d = pi/2 sin(2 pi t) + pi, ell_d = 0.2 sin(2 pi t) + 1.
# q_d = offset + amplitude sin(2 pi frequency t + phase); checked by test_node_config.py.
trajectory_generator:
  ros__parameters:
    rate: 1000.0        # Hz, the reference sample grid: keep it equal to the plant rate
    lookahead: 0.05     # s, lockstep: samples published ahead of the latest /clock
    phi:
      amplitude: 1.5707963267948966  # rad
      frequency: 1.0                 # Hz
      offset: 3.141592653589793      # rad
      phase: 0.0                     # rad
    ell:
      amplitude: 0.2    # m
      frequency: 1.0    # Hz
      offset: 1.0       # m
      phase: 0.0        # rad
