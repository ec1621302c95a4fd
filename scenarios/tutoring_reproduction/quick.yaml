# Quick variant (tests, CI): one tutor, three demonstrations (one carried high in the
# second set), one reproduction per batch.
n_tutors: 1
demos_per_tutor: 3
high_demos: 1
obstacle_per_tutor: 0
linked_per_tutor: 0
infeasible_per_tutor: 0
