"""Plots, one module per subject (matplotlib is imported only where a plot is made)."""
