"""Permutations of the disks' slots (NumPy): the engine renumbers its slots by grid cell,
and every reader of a checkpoint or a snapshot maps slots back to the disks' ids."""

import numpy as np


def inverse(perm: np.ndarray) -> np.ndarray:
    """The permutation that undoes ``perm``: ``inverse(perm)[perm[k]] == k``."""
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm), dtype=perm.dtype)
    return inv
