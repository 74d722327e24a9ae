"""Robot adapters: one per embodiment, each mapping operator-interface commands to a MuJoCo controller.

The adapter contract and the registry arrive with the embodiment issues; this package exists so that the
distribution's layout is fixed from the start.
"""
