"""Plots: functions take data and return a matplotlib Figure (Agg backend)."""
