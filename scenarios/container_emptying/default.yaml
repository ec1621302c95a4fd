# container_emptying defaults: equal to Config() (tests/scenarios/test_container_emptying.py).
# Times in s, angles in rad, forces in N, torques in N m.
time_step_s: 0.001          # plant step (SAP, point contact)
sensor_period_s: 0.001      # F/T sample, filter and integration period
control_period_s: 0.01      # teacher / policy period; demonstrations are sampled at it
cutoff_hz: 5.0              # Butterworth low-pass
filter_order: 2
noise_torque: 0.002         # F/T noise standard deviations
noise_force: 0.05
vibration_gain: 0.02        # box vibration (ForceTorqueSensor)
positions: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]   # demonstrated initial positions (paper §V)
demos_per_position: 3
position_jitter_m: 0.004
settle_s: 0.2               # the F/T stream (and the task clock) starts here
demo_time_limit_s: 10.0
done_hold_s: 0.3            # recording kept after the ball has left
n_features: 2               # wrench channels kept by mutual information
n_states: 4                 # HMM states, all positions
n_states_subset: 3          # HMM states on subset_positions (Fig. 3)
subset_positions: [1, 2, 3, 4]
time_limit_s: 30.0          # closed-loop time limit per trial
random_seed: 2012           # random and centre starts
fit_seed: 0                 # hmmlearn initialisation, MI estimator
trained_closed_loop: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
n_centre: 20                # closed-loop starts in the centre disc
teacher_reference: true     # the teacher from every closed-loop start too
aliased:                    # the sill box: the GMRa claim where inputs alias (aliased.py)
  enabled: true
  positions: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]   # ids into aliased.SILL_POSITIONS
  demos_per_position: 3
  n_states: 6               # HMM states (back, run, along wall, done, ...)
  n_trials: 20              # random starts in the front of the box, paired
