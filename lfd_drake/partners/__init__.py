"""Simulated humans -- teachers, users, tutors -- as pure numpy behaviour models.

Nothing here imports pydrake: a partner model can be used in a notebook, a test or another
simulator; :mod:`lfd_drake.systems.partners` wraps them as Drake systems.
"""
