"""A whole run: deposition with its outputs, stages in sequence, output cadence."""
