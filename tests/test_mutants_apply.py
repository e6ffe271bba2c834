"""``python -m tests.mutants`` mutates the engine at exact lines (tests/mutants.py): each
mutant's text must still be in its file once, or the mutation run refuses it. Checked here,
without kernels, so that a refactor that moves a line says so in the suite."""

from pathlib import Path

import pytest

from .mutants import MUTANTS

PACKAGE = Path(__file__).resolve().parents[1] / "taichi_dem"


@pytest.mark.parametrize("mutant", MUTANTS, ids=[m.name for m in MUTANTS])
def test_each_mutant_s_text_is_in_its_file_once(mutant):
    text = (PACKAGE / mutant.path).read_text()
    assert text.count(mutant.before) == 1, (mutant.path, mutant.before)
    assert mutant.after != mutant.before
