"""Signal conditioning systems: filters, mass compensation, integrators, feed-forward."""
