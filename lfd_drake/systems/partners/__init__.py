"""LeafSystem wrappers of the pure partner models in :mod:`lfd_drake.partners`."""
