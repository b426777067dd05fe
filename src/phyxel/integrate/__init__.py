"""Explicit time integration: leap-frog (kick–drift–kick) and the automatic time step."""
