"""tests/conftest.py's hook: where the tools are required (TAICHI_DEM_REQUIRE_TOOLS=1 or
CI=true), a skip for a missing tool fails; elsewhere, and for any other reason, a skip stays a
skip. Checked on a generated test file run by pytest in this process (pytester), with the
hook imported from tests/conftest.py."""

import pytest

pytest_plugins = ["pytester"]

TESTS = '''
import pytest


def test_lammps():
    pytest.skip("LAMMPS not found: no `lmp` on the PATH (set $LMP, or install Debian's "
                "`lammps` package); LAMMPS runs skipped")


def test_vtk():
    pytest.skip("the vtk package is not installed")


@pytest.mark.skipif(True, reason="no Vulkan driver found (Debian: apt-get install "
                                 "mesa-vulkan-drivers)")
def test_vulkan():
    pass


@pytest.fixture(scope="module")
def xvfb():
    pytest.skip("Xvfb not found (Debian: apt-get install xvfb)")


def test_window(xvfb):
    pass


def test_window_again(xvfb):
    pass


def test_not_a_tool():
    pytest.skip("this machine has CUDA")


@pytest.mark.xfail(reason="LAMMPS not found, but an xfail", strict=True)
def test_xfail():
    assert False


def test_passes():
    pass
'''


@pytest.fixture
def run(pytester, monkeypatch):
    pytester.makeconftest("from tests.conftest import pytest_runtest_makereport  # noqa: F401")
    pytester.makepyfile(test_tools=TESTS)
    monkeypatch.delenv("TAICHI_DEM_REQUIRE_TOOLS", raising=False)
    monkeypatch.delenv("CI", raising=False)

    def go(**env):
        for key, value in env.items():
            monkeypatch.setenv(key, value)
        return pytester.runpytest_inprocess("-p", "no:cacheprovider", "-p", "no:xdist", "-rA")

    return go


def test_missing_tools_skip_where_not_required(run):
    result = run()
    result.assert_outcomes(passed=1, skipped=6, xfailed=1)
    assert result.ret == 0


@pytest.mark.parametrize("env", [{"TAICHI_DEM_REQUIRE_TOOLS": "1"}, {"CI": "true"}],
                         ids=["TAICHI_DEM_REQUIRE_TOOLS", "CI"])
def test_missing_tools_fail_where_required(run, env):
    result = run(**env)
    # in the test body: failed; in setup (skipif mark, module fixture, once per test): error
    result.assert_outcomes(passed=1, failed=2, errors=3, skipped=1, xfailed=1)
    assert result.ret != 0
    text = result.stdout.str()
    for name in ("test_lammps", "test_vtk"):
        assert f"FAILED test_tools.py::{name}" in text
    for name in ("test_vulkan", "test_window", "test_window_again"):
        assert f"ERROR test_tools.py::{name}" in text
    assert "SKIPPED" in text and "this machine has CUDA" in text
    assert "a required tool is missing" in text and "LAMMPS not found: no `lmp`" in text


def test_a_required_tools_setting_of_0_or_false_requires_nothing(run):
    result = run(TAICHI_DEM_REQUIRE_TOOLS="0", CI="false")
    result.assert_outcomes(passed=1, skipped=6, xfailed=1)


def test_a_part_of_a_test_that_needs_a_missing_tool(monkeypatch, capsys):
    """tests.helpers.tool_part_missing: the print-and-return of a test part (the OVITO and
    VTK checks of tests/test_trajectory.py's real run) fails where the tools are required."""
    from .helpers import tool_part_missing

    monkeypatch.delenv("CI", raising=False)
    monkeypatch.delenv("TAICHI_DEM_REQUIRE_TOOLS", raising=False)
    tool_part_missing("VTK part: the vtk package is not installed")
    assert "part skipped: VTK part" in capsys.readouterr().out
    monkeypatch.setenv("TAICHI_DEM_REQUIRE_TOOLS", "1")
    with pytest.raises(pytest.fail.Exception, match="vtk package is not installed"):
        tool_part_missing("VTK part: the vtk package is not installed")
