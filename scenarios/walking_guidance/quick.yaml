# Quick variant (tests, CI): only the overrides of default.yaml.
training_s: 12.0
validation_s: 8.0
n_inducing: 40
n_subset: 150
max_iter: 30
cv_folds: 3
cv_max_samples: 400
samples_grid: [50, 100, 200]
n_partners: 1
episodes_per_partner: 5
free_trials: 1
free_s: 12.0
