# /plant_simulator without external disturbance (the paper's nominal case).
# Every key is checked against the node's schema by test/nodes/test_node_config.py;
# `plant_simulator --help` lists all parameters with ranges. mode comes from the launch file.
plant_simulator:
  ros__parameters:
    rate: 1000.0                 # Hz, one RK4 step per period
    case: nominal                # nominal | disturbed | custom (disturbance.* below)
    x0: [3.141592653589793, 0.0, 1.0, 0.0]  # [phi, phi_dot, ell, ell_dot], at rest upright
    command_timeout: 0.1         # s without a valid command before the safe input u = [0, 0] A
    latch_phase: 0.9             # realtime: wait this share of a period for a late command
    wait_for_first_command: true # realtime: hold x0 until the controller is there
    status_rate: 10.0            # Hz, ~/status
    publish_disturbance: true    # ~/disturbance, the true lumped disturbance w
    clock_every: 10              # lockstep: /clock every 10 steps (10 ms of simulated time)
    arm:                         # true coefficients of (28)-(29), section 5 (read-only)
      mass: 1.0                  # kg
      alpha_m: 0.35              # N m/A
      alpha_s: 0.85              # N m/rad
      alpha_f: 0.45              # N m s/rad
      k_m: 0.35                  # N/A
      k_s: 0.85                  # N/m
      k_f: 0.45                  # N s/m
      gravity: 9.81              # m/s^2
