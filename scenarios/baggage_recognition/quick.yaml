# The quick variant (tests, `--quick`): over default.yaml, only these change.
window_sweep: [15, 30, 60]
noise_sweep: [1.0, 3.0]
calibration_trials: 2
occlusion_sweep: [0.28, 0.8]
occlusion_windows: [30]
