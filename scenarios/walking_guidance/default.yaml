time_step_s: 0.001
sensor_period_s: 0.01
gait:
  step_time: 0.5
  double_support: 0.15
  step_height: 0.018
  foot_separation: 0.1
  walk_height: 0.225
  crouch_height: 0.175
  height_rate: 0.08
  max_forward: 0.1
  max_backward: 0.06
  max_lateral: 0.04
  max_turn: 0.3
  horizon_steps: 6
  zmp_weight_r: 0.0001
  control_period: 0.005
  arm_posture: [-0.9, 0.15, -0.7]
noise:
  encoder_std: 0.0005
  accel_std: 0.05
  pressure_std: 0.1
  dropout_prob: 0.0
  dropout_len: 5
behaviours: [walk, side_step, stand]
training_s: 60.0
validation_s: 45.0
n_components: 6
n_inducing: 100
n_subset: 300
max_iter: 100
observer_kernel: auto
cv_folds: 5
cv_max_samples: 2000
samples_grid: [100, 250, 500, 1000, 2000]
false_alarms_per_min: 0.5
behaviour_axes:
  side_step: lateral
  stand: vertical
  walk: longitudinal
mask_startup_s: 1.6
mask_after_change_s: 0.5
validation_hold_s: [3.0, 8.0]
std_cap_quantile: 0.9
envelope:
  k: 3.0
  k_per_parameter: {}
  release_ratio: 0.8
  on_ticks: 3
  off_ticks: 10
  hold_ticks: 10
  max_abs: {}
  default_max_abs: 1000.0
  axes:
    lateral: com_y
    longitudinal: cop_x
    vertical: com_z
  signs:
    lateral: 1.0
    longitudinal: 1.0
    vertical: 1.0
adaptation:
  dt: 0.01
  kp_longitudinal: 20.0
  kd_longitudinal: 0.0
  kp_lateral: 5.0
  kd_lateral: 0.0
  kp_vertical: 50.0
  kd_vertical: 0.0
  max_forward: 0.1
  max_backward: 0.06
  max_lateral: 0.04
  max_accel: 0.1
  max_lateral_accel: 0.2
  max_stand_rate: 1.0
  engage: 0.001
  release: 0.0002
  forward_leak_s: 0.0
partner_seed: 2014
n_partners: 6
episodes_per_partner: 10
kinds: [forward, backward, left, right, lift]
onset_s: [2.0, 4.0]
magnitude_n: [2.0, 15.0]
after_s: 2.0
walk_speed: 0.03
free_trials: 10
free_s: 60.0
hold_s: 10.0
