# baggage_recognition defaults: equal to Config() (tests/scenarios/test_baggage_recognition.py).
# Keys are documented in Config's docstring and docs/scenarios/baggage_recognition.md.
n_states: 20                 # HRI HMM states N (paper: 20)
n_object_states: 4           # object HMM states P
gamma: 0.4                   # object-model weight of eq. (5) (paper: 0.4)
window: 30                   # window F in frames (30 = 1 s)
min_covar: 0.05              # variance floor (standardised features)
rest_tol: 0.25               # rest tolerance (rad) of segmentation and scored ticks
none_threshold: 0.5          # confidence bar without a rest model
rest_model: true             # learn and use the rest hypothesis
rest_object: sticky          # object-layer rest model: sticky | histogram
rest_window: null            # F_r of the two-stage decision (null: min_observed = 5)
object_duration_prior: 1.0   # Dirichlet duration prior of the object HMMs (0: ML)
heights_m: [1.62, 1.68, 1.74, 1.8, 1.88]
locations:
- [1.3, 0.35]
- [1.2, 0.0]
- [1.3, -0.35]
noise_scale: 1.0
participant_seed: 7
gamma_sweep: [0.0, 0.1, 0.2, 0.4, 0.7, 1.0, 1.5, 2.0]
window_sweep: [10, 20, 30, 45, 60, 90]
noise_sweep: [0.0, 0.5, 1.0, 2.0, 3.0]
occlusion_sweep: [0.28, 0.4, 0.5, 0.6, 0.8]
occlusion_windows: [30, 60]
calibration_trials: 15
