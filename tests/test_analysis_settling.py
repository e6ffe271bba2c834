"""Reading settling from a thermo log and the floor disks' speeds (NumPy only)."""

import numpy as np
import pytest

from taichi_dem.analysis.settling import first_below, floor_disk_speeds, raw_ke_per_disk
from taichi_dem.core.walls import WALL_BOTTOM, WALL_LEFT


def test_first_below_is_the_first_tested_step_under_the_threshold():
    steps = np.array([0, 1000, 2000, 3000, 4000])
    values = np.array([0.0, 1e-9, 5e-13, 2e-12, 1e-14])  # dips, comes back, falls again
    assert first_below(steps, values, 1e-12) == 2000  # a run stops at its first pass
    assert first_below(steps, values, 1e-13) == 4000
    assert first_below(steps, values, 1e-15) is None
    assert first_below(steps[:1], values[:1], 1.0) is None  # step 0 never counts


def test_raw_ke_per_disk_counts_translation_and_spin_of_every_disk():
    thermo = {"ke_trans": np.array([3.0, 0.3]), "ke_rot": np.array([1.0, 0.1]),
              "n_disks": np.array([4, 4])}
    assert raw_ke_per_disk(thermo) == pytest.approx([1.0, 0.1])


def test_floor_disk_speeds_picks_the_disks_on_the_floor_once():
    state = {"vel": np.array([[3.0, 4.0], [1.0, 0.0], [0.0, 2.0]]),
             "omega": np.array([-10.0, 0.0, 5.0]), "radius": np.array([0.5, 0.5, 0.1]),
             "wall_contact_i": np.array([0, 2, 0, 1]),
             "wall_id": np.array([WALL_BOTTOM, WALL_BOTTOM, WALL_BOTTOM, WALL_LEFT])}
    speed, rim = floor_disk_speeds(state)
    assert speed == pytest.approx([5.0, 2.0])  # disks 0 and 2; disk 1 is on the left wall
    assert rim == pytest.approx([5.0, 0.5])
