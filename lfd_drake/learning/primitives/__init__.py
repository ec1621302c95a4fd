"""Movement primitives of the interactive tutoring framework (seed 003, §II-A..C).

One concept per module, numpy/scipy/scikit-learn only (never pydrake):

* :mod:`.taskspace` -- the relative task space (carried object w.r.t. the target object,
  position + yaw) and the *observation memory* of demonstrated trajectories.
* :mod:`.alignment` -- DTW of every demonstration to a reference (dtaidistance, C path).
* :mod:`.primitive` -- GMM on (time, task space) + GMR: the *movement primitive memory*.
* :mod:`.attractor` -- linear attractor dynamics and the gradient-based optimisation of the
  attractor sequence (variance-weighted similarity, collisions, kinematics), with the
  infeasibility prediction.
* :mod:`.body_schema` -- attaching a grasped object to an effector (the task frame).
* :mod:`.sequence` -- the sequence layer: states and event-driven transitions.
"""
