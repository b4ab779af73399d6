"""Workflows: typed inputs to typed results, no printing and no file I/O of their own."""
