"""User-study tools: protocols, schedules, response sheets, statistics, scripted studies and reports.

Filled by the user-study issue; this package exists so that the distribution's layout is fixed from the start.
"""
