# Quick variant (tests, CI): fewer demonstrations, two BIC candidates, 5 s trials and a
# plan that covers every behaviour in six trials.
demo_lifts: 2
bic_candidates: [3, 4]
trial_duration_s: 5.0
plan: [leader, follower, follower_to_leader, abrupt_stop, leader_to_follower, double_switch]
