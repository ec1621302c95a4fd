# Quick variant (tests, CI): only the overrides of default.yaml.
positions: [1, 2, 3, 4, 5, 8]
demos_per_position: 2
time_limit_s: 10.0
demo_time_limit_s: 8.0
trained_closed_loop: [3]
n_centre: 2
aliased:
  positions: [2, 3, 4, 8]
  demos_per_position: 2
  n_trials: 1
