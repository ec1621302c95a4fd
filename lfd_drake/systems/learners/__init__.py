"""Every learner's LeafSystem: a fitted model, named ports, all state in the Context."""
