"""The safety layers of the thesis: kinematic (A), braking (B), risk (C)."""
