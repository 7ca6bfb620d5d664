"""Foundations: errors, cache and run folders, plane geometry, the wheelchair model.

NumPy only; nothing here knows of an optimiser, a scenario file or a plot.
"""
