"""Sensors as Drake systems: force/torque, wrist force, skeleton tracker, object detector."""
