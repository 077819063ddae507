"""The shields the thesis' methods are compared with: none, reward penalties (training-time), QP safety layer."""

from baselines.none import NoShield

__all__ = ["NoShield"]
