"""The generic walker: ZMP-preview walking for any biped described by a :class:`WalkerConfig`, with
Pinocchio kinematics and mink inverse kinematics (see ``docs/walker.md``)."""

from embodiments.walker.config import BalanceConfig, GazeJoint, Sole, WalkerConfig
from embodiments.walker.controller import WalkerController, add_soles

__all__ = ["BalanceConfig", "GazeJoint", "Sole", "WalkerConfig", "WalkerController", "add_soles"]
