"""Perception and attention of the interactive-tutoring scene (seed 003, §II-A and §III):
the known-object database and shape geometry, the persistent object memory, the kinematic
tutor model, posture commands, hand--object segmentation (eqs. (1)--(6)) and saliency with
the gaze point (eq. (7)). Pure numpy; no pydrake."""
