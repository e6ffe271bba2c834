"""Files of a run's state: final.npz and checkpoints (NumPy only, atomic writes)."""
