"""The safety layers of the thesis behind one interface (`shields.base.Shield`): kinematic (A, chapter 3),
braking (B, section 4.5), learned backup and risk (C, planned)."""

from shields.base import Shield, ShieldConfig, ShieldResult

__all__ = ["Shield", "ShieldConfig", "ShieldResult"]
