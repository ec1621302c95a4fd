# baggage_handover defaults: equal to Config() (a test checks). Keys: Config's docstring and
# docs/scenarios/baggage_handover.md.
n_states: 20
n_object_states: 4
gamma: 0.4
window: 30
min_covar: 0.05
rest_tol: 0.25
none_threshold: 0.5
object_duration_prior: 1.0
heights_m: [1.62, 1.68, 1.74, 1.8, 1.88]
locations:
- [1.3, 0.35]
- [1.2, 0.0]
- [1.3, -0.35]
noise_scale: 1.0
participant_seed: 7
D: 0.3
w_mode: eq7
w_approach: 0.3
confirm_ticks: 3
give_up_s: 10.0
time_step: 0.002
max_duration_s: 60.0
recognisers: [pahmm, hrihmm]
ablations: true
D_sweep: [0.1, 0.6]
ablation_trials: 15
robustness: false
robustness_trials: 15

