"""shieldbench: scenes."""
