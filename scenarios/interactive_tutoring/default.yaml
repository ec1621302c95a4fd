# interactive_tutoring defaults: equal to Config() (tests/test_scenario_contract.py).
# Times in s, lengths in m, angles in rad. Perception constants chosen a priori
# (docs/scenarios/interactive_tutoring.md); tutor_model.tutor_yaw and attention.head are
# set from the scene when the diagram is built.
time_step_s: 0.004
n_tutors: 10
demos_per_tutor: 5
stick_demos_per_tutor: 2
with_highlight: true
with_posture: true
height_min_m: 1.55
height_max_m: 1.85
iou_threshold: 0.5
highlight_window_s: 1.0
recent_highlight_s: 10.0
tracker:
  sigma_object_m: 0.003
  sigma_yaw_rad: 0.03
  sigma_hand_m: 0.008
  sigma_head_m: 0.008
  p_drop_frame: 0.01
  p_miss_object: 0.02
  p_miss_hand: 0.02
  latency_frames: 2
  objects_need_view: true
  occlusion_margin_m: 0.02
  p_occluded_miss: 0.3
  occluded_bias_m: 0.012
  grasp_radius_m: 0.05
  hand_bias_min_m: 0.01
  hand_bias_max_m: 0.03
memory:
  median_window: 3
  pose_cutoff_hz: 10.0
  velocity_window: 7
  velocity_hold_s: 0.25
  confidence_tau_s: 1.0
  position_bound_m: 5.0
tutor_model:
  tutor_yaw: 0.0
  height_frames: 30
  task_gain: 0.5
  n_iterations: 1
  damping: 0.05
  rest_weight: 0.1
  rest_posture: [0.3, 0.1, 0.0, 0.6, 0.0, 0.0]
  occlusion_tau_s: 0.3
  reach_margin: 1.3
  grasp_distance_m: 0.05
  grasp_gain: 0.5
  grasp_weight: 0.05
  min_elbow_rad: 0.2
  head_gain: 0.5
  default_head_W: [0.0, 0.0, 1.64]
posture:
  up_m: 0.0
  down_m: -0.1
  debounce_s: 0.2
segmentation:
  c1: -100.0
  c2: 0.05
  c3: -20.0
  c4: 0.2
  c5: 40.0
  c6: 0.08
  c7: 40.0
  c8: 0.08
  start_threshold: 0.65
  end_threshold: 0.45
  velocity_window: 7
  position_bound_m: 5.0
  velocity_bound: 50.0
attention:
  decay_tau_s: 3.0
  motion_speed_m_s: 0.15
  motion_gain: 10.0
  speed_cutoff_hz: 3.0
  pointing_rate: 4.0
  pointing_radius_m: 0.08
  pointing_min_extension: 0.75
  tutor_yaw: 3.141592653589793
  pointing_min_gap_m: 0.0
  handling_rate: 2.0
  hysteresis: 0.1
  c_s: 0.2
  border_gain: 2.0
  border_max: 2.0
  w_head: 0.0
  default_gaze_W: [0.6, 0.0, 0.8]
  head:
    camera_position_W: [0.0, 0.0, 1.5]
    base_yaw: 0.0
    hfov_deg: 70.0
    vfov_deg: 55.0
    pan_limits: [-1.3963, 1.3963]
    tilt_limits: [-0.35, 0.85]
