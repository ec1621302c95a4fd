# The quick variant (tests, `--quick`): over default.yaml, only these change.
recognisers: [pahmm]
ablations: false
max_duration_s: 45.0
