"""Robot controllers that are not learners: IK blending, walking, task-space execution.

Each is a LeafSystem with named ports and all state in the Context; the numerical core
lives in ``lfd_drake.learning`` (or in the module itself when it needs pydrake).
"""
