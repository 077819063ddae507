"""shieldbench: baselines."""
