"""Features computed from raw signals: skeleton angles, object states, mutual information."""
