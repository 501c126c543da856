track:
  name: monteblanco
  v_top_mps: null
  accel_scale: 1.0
  brake_scale: 0.77
  lateral_scale: 0.9
vehicle:
  name: edgar
  m: 2520.0
  I_z: 13600.0
  l_f: 1.484
  l_r: 1.644
  rho: 1.225
  S: 2.9
  c_d: 0.35
  g: 9.81
  length: 4.973
  width: 1.941
  tyre_front:
    B: 10.0
    C: 1.3
    D: 15591.427
    E: 0.97
  tyre_rear:
    B: 10.0
    C: 1.6
    D: 24629.523
    E: 0.97
  delta_max: 0.61
  omega_max: 0.322
  jerk_min: -8.0
  jerk_max: 6.0
  v_lon_guard: 1.0
  ggv:
    v_switch_mps: 11.11
    v_switch_high_mps: 12.0
    ax_max_low_mps2: 3.0
    ax_max_high_mps2: 2.5
    ax_min_low_mps2: -4.5
    ax_min_high_mps2: -3.5
    ay_max_mps2: 5.886
disturbance:
  name: paper
  period_s: 30.0
  sigma:
    xy:
    - 0.1
    - 0.3
    psi:
    - 0.008
    - 0.017
    v_lon:
    - 0.5
    - 1.0
    v_lat:
    - 0.5
    - 1.0
    psi_dot:
    - 0.04
    - 0.08
    delta_f:
    - 0.001
    - 0.0017
sim:
  dt: 0.02
  substeps: 4
  duration_s: 110.0
  off_track_margin_m: 1.0
  h_tolerance: 0.02
  start_s: 0.0
  stop_at_lap: false
  actuation: planned_acceleration
  estimate_window:
    x_pos: 1
    y_pos: 1
    psi: 4
    v_lon: 2
    v_lat: 2
    psi_dot: 3
    delta_f: 4
    a: 2
  reference: arc_length
  reference_from: 'true'
  name: paper
  plant: {}
estimator:
  name: none
  window_s: 4.0
  warmup_s: 1.0
  model_error_std: {}
controller:
  name: snmpc
  sigma_assumption: accurate
  mpc:
    Ts: 0.08
    'N': 38
    w_y:
    - 2.8
    - 2.8
    - 0.4
    - 0.2
    w_u:
    - 38.1
    - 101.4
    weight_scale: 0.01
    terminal_factor: 12.5
    slack_l1: 106.7
    slack_l2: 9.9
    brake_at_high_limit: true
    h_first_node: 1
    n_samples: 10
    pce_points: hammersley
    pce_degree: 2
    var_eps: 1.0e-06
    kappa: 0.42
    n_u: 25
    sigma_w:
    - 0.8
    - 0.35
    - 0.035
    infeasible_slack_tol: 0.5
    infeasible_from_node: 3
    sideslip_max_rad: 0.6
    v_lon_min_mps: 1.0
    heading_curvature: true
    globalization: line-search
    line_search_steps: 3
    qp_iter_limit: 500
    qp_time_limit_s: 0.02
    dt_call: 0.02
    compile: true
    cflags:
    - -O3
    - -march=native
    - -fno-math-errno
    - -fno-trapping-math
    - -fassociative-math
    - -fno-signed-zeros
    - -freciprocal-math
adapt:
  mode: uph
rl:
  switch_fraction: 0.8
  reward_A: 1.0
  reward_violated: 0.0
  reward_violated_mode: replace
  sigma_lat_m: 1.0
  truncate_on_infeasible: true
  time_limit_s: 150.0
  random_start: true
  ref_stride: 2
  stop_at_lap: true
  tracks: []
  assumption_factor: []
  assumption_redraw: episode
  assumption_scenarios: []
  assumption_scenario_share: 0.5
  observe_estimate: false
  choose_estimate: false
  kappa_schedule:
    track: ''
    spans: []
    kappa: 0.0
ppo:
  name: default
  learning_rate: 0.0007
  n_steps: 512
  batch_size: 64
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  net_arch:
  - 64
  - 64
  total_steps: 8192
  checkpoint_every: 1000
  eval_every: 2000
  eval_episodes: 3
  eval_scenarios: []
  eval_early_stop_penalty_m: 10.0
  eval_violation_penalty_m: 0.0
  eval_infeasible_penalty_m: 0.0
  eval_score: e_lat
  keep_evaluated: false
  init_logit: 2.0
  init_policy: ''
algo:
  iterations: 1
  episodes: 2
  beta: 1.0
  decay: 0.5
  epochs: 50
  batch_size: 64
  learning_rate: 0.001
  name: dagger
oracle:
  noise: sampled
  draws: 4
  objective: e_lat
  lookahead: 2
  kappa:
  - 0.0
  - 0.2
  - 0.4
  - 0.7
  - 1.0
  - 1.5
  n_u:
  - 5
  - 15
  - 25
  - 38
paths:
  runs_dir: ''
  tracks_dir: ''
  cache_dir: ''
seed: 0
tag: il-uph-sampled-e_lat-bc
scenario: ''
