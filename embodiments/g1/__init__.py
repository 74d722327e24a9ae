"""The Unitree G1 humanoid (29 DoF) from example-robot-data, walking with Unitree's released policy."""
