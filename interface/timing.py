"""Timing of the operator interface: commands and poses stream at 50 Hz (the paper's rate)."""

#: Command and pose rate, frames per second.
CONTROL_HZ: int = 50
#: Seconds between two frames.
DT: float = 1.0 / CONTROL_HZ
