"""Turning run logs into figures, tables and metrics."""
