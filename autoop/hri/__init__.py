"""Simulated human-robot interaction: a simulated person, a scripted expert operator, closed-loop collection."""
