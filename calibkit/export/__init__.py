"""Exports for robot controllers."""
