"""Model-based locomotion pieces shared by legged adapters: leg IK, ZMP preview control, footstep planning."""
