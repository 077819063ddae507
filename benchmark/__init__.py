"""shieldbench: benchmark."""
