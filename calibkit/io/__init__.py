"""File formats: CSV tables, parameter files, atomic writes."""
