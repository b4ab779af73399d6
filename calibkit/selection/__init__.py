"""Optimal pose selection (thesis Sec. 4.3): observability criteria, DETMAX, modified DETMAX,
and candidate poses under measurement constraints."""
