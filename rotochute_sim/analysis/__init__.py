"""Holding the model against measurements: replay, phases, channels, compare, discovery, fit and reports."""
