"""The shields the thesis' methods are compared with: none, reward penalties (training-time), QP safety layer.
Each implements `shields.base.Shield`."""

from baselines.none import NoShield
from baselines.penalties import HardPenalty, SoftPenalty
from baselines.qp import QPConfig, QPSafetyLayer

__all__ = ["HardPenalty", "NoShield", "QPConfig", "QPSafetyLayer", "SoftPenalty"]
