"""Schedules: the loop order of a step's phases (serial, team, parallel), the team's
threads and the probe that picks a mode."""
