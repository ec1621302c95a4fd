# collaborative_lifting: the full defaults (equal to Config(); a test checks it).
# Override with `--config FILE.yaml` or `--set admittance.kp=5.0`.
time_step_s: 0.005          # plant step (SAP)
control_dt_s: 0.005         # control / sensor period (200 Hz), also admittance.dt
x0_m: 0.8                   # start height of the gripper
trial_duration_s: 6.0       # time limit of a trial (success judged at its end)
demo_duration_s: 4.0        # one teleoperated demonstration
demo_lifts: 4               # lifts per teaching partner and per role set
bic_candidates: [2, 3, 4, 5, 6]   # K candidates per role (BIC)
# Eq. (4) and the guard's untaught settings. dt, guard, guard_threshold,
# guard_engage_nats, guard_goal_x (absent: None), guard_goal_band, guard_quiet_speed and
# guard_max_jerk are set per run from the control period, the variant, the taught
# calibration and the task (controller_params).
admittance:
  kp: 4.0                   # position gain kappa^p (1/s^2)
  kv: 12.0                  # velocity gain kappa^v (1/s)
  dt: 0.005
  max_accel: 3.0            # |xdd*| limit (m/s^2)
  max_speed: 0.6            # |xd*| limit (m/s)
  guard: false
  guard_threshold: -.inf
  guard_engage_nats: 0.0
  guard_engage_s: 0.1       # fixed-dwell engage time (guard_cusum: false)
  guard_release_nats: 5.0   # release level above the threshold (nats)
  guard_release_s: 0.5      # sustained recovery before a release (s)
  guard_release_backoff: 1.0   # growth of the release time per release (2: doubling)
  guard_quiet_predicted: false # quiet release only where the law's next move is demonstrated
  guard_tau: 0.1            # blend factor time constant (s)
  guard_damping: 60.0       # passive follower damping B_c (N s/m)
  guard_max_jerk: .inf
  guard_quiet_force: 2.0    # quiet release: |F| below this (N) with the beam at rest
  guard_quiet_speed: 0.0
  guard_goal_band: 0.0
  fault_hold_ticks: 40      # bad samples before the held command decays
gmr_mode: mixed             # mixed | joint | input (see docs/scenarios/collaborative_lifting.md)
force_noise_N: 0.3          # wrist F/T noise
compensate_inertia: true    # remove the beam's inertia (known mass) from the wrist force
n_subjects: 13              # test subjects
population_seed: 2024       # subject population and trial plan
behaviour_mix:              # uninstructed trials
  leader: 0.4
  follower: 0.28
  follower_to_leader: 0.16
  leader_to_follower: 0.1
  double_switch: 0.06
n_abrupt_stop: 6            # abrupt-stop trials among the first 71
plan: []                    # fixed behaviour cycle (quick.yaml)
guard_quantile: 0.005       # threshold: this quantile of the held-out log-likelihood
guard_margin: 0.0           # ... minus this (nats)
guard_cusum: true           # CUSUM engage level (false: fixed dwell)
guard_jerk_factor: .inf     # jerk limit while blending, x the demonstrated maximum
guard_goal_hold: true       # no release within goal_band_m of the taught goal
goal_band_m: 0.06           # success: end within this of the goal ...
settle_speed: 0.03          # ... and settled (also the guard's quiet speed)
max_force_N: 30.0           # success: peak wrist force
jerk_factor: 3.0            # success: peak jerk below this x the demonstrated maximum
speed_ratio_range: [0.5, 1.6]   # success: peak speed / demonstrated peak speed
max_dip_m: 0.03             # success: largest downward excursion
dropout: [2.0, 2.15]        # force-sensor dropout of `run` (s)
partner_height_m: 1.75      # drawn partner in recordings (no physics)
adaptive_partners: true     # also the condition in which subjects adapt to the robot
