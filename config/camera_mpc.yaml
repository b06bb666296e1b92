# Heading MPC settings of the camera controller (thesis §5.3), written by scripts/tune_mpc.py.
# weights: h_p, h_u and mu_psi, mu_r, mu_rdot, mu_du of (5.17)-(5.18), tuned by PSO (5.28)-(5.29).
# T_mpc, control_period (s); u_max (rad/s^2) bound (5.19); hold foh|zoh; solver auto|explicit|osqp;
# smoothing_sigma (s): non-causal low-pass of pitch/roll/zoom; rate_margin: fraction of the camera
# rate the references are limited to. `tuning` is the report of the run (informative).
weights:
  hp: 10
  hu: 5
  mu_psi: 1.0
  mu_r: 0.04700317570943407
  mu_rdot: 0.0005584906160646056
  mu_du: 1.0309506786060385e-05
T_mpc: 0.1
control_period: 0.01
u_max: 3.0
hold: foh
solver: auto
rate_reference: zero
smoothing_sigma: 0.3
rate_margin: 0.9
tuning:
  drone: bebop2
  scenario: ramp 45 deg at 18 deg/s, template +-1.5 deg
  cost:
    squared_error: 0.0002086007671370151
    template: 0.0
    overshoot: 0.0
    undershoot: 0.0
    total: 0.0002086007671370151
  max_error_to_ideal_deg: 0.08966913340119952
  overshoot_deg: 0.0
  undershoot_deg: 0.0
  max_rate_deg_s: 17.996011306083126
  per_horizon:
    10x3: 0.0005819561035830431
    10x5: 0.0002086007671370151
    15x4: 0.0005684189453004922
    20x5: 0.049968359335280134
  pso:
    particles: 24
    iterations: 30
    seed: 0
    seconds: 102.9
