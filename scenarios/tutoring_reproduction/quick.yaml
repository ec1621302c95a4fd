# Quick variant (tests, CI): one tutor, one reproduction per batch.
n_tutors: 1
demos_per_tutor: 5
obstacle_per_tutor: 0
infeasible_per_tutor: 0
