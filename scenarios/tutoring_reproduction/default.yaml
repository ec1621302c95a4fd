# tutoring_reproduction defaults: equal to Config() (tests/test_scenario_contract.py).
# Times in s, lengths in m, angles in rad unless the key says deg.
time_step_s: 0.01
control_period_s: 0.02
check_period_s: 0.02
log_period_s: 0.05
robot_model: baxter_head_tilt
n_tutors: 5
demos_per_tutor: 5
high_demos: 2
high_path_height_m: [0.28, 0.34]
noise_m: 0.002
noise_yaw: 0.01
demo_source: perception
demo_time_step_s: 0.004
n_components: 0
bic_candidates: [2, 3, 4, 5, 6, 7, 8]
n_steps: 100
obstacle_per_tutor: 4
linked_per_tutor: 2
infeasible_per_tutor: 2
time_limit_s: 30.0
final_hold_s: 1.2
rest_s: 1.0
tol_xy_m: 0.015
tol_yaw_deg: 10.0
table_top_z: 0.9
optimizer:
  n_attractors: 20
  stiffness: 100.0
  similarity_weight: 1.0
  collision_weight: 100000.0
  kinematics_weight: 100000.0
  object_radius: 0.025
  variance_floor: 0.002
  collision_tolerance: 0.005
  max_iter: 200
  finger_sphere: [0.0, 0.0, 0.02, 0.06]
  hand_sphere: [0.0, 0.0, 0.1, 0.07]
  restart_lifts: [0.1, 0.2, 0.3]
