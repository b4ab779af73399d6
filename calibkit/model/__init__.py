"""Kinematic model: parameter table, parametric chain, MDH/Hayati description, URDF adapter."""
