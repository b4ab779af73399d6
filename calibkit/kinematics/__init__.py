"""Inverse kinematics: closed form for spherical-wrist 6R arms, numerical for any chain."""
