"""Taichi: everything a time step touches, and the driver that runs it."""
