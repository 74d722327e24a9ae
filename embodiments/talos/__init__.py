"""PAL Robotics' TALOS (example-robot-data) on the generic walker: a config, a capability table and clips."""
