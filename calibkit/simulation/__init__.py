"""Simulated robots and measurements (thesis chapter 5)."""
