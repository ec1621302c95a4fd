# Quick variant (tests, CI): only the overrides of default.yaml. One tutor, one stacking
# demonstration without highlight or posture: exactly one true object movement.
n_tutors: 1
demos_per_tutor: 1
stick_demos_per_tutor: 0
with_highlight: false
with_posture: false
