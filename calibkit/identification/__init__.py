"""Identification: residuals, analytic Jacobian, identifiability, solvers, uncertainty."""
