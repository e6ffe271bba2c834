"""The error lines docs/RELIABILITY.md quotes (section 1) are what the command prints: each is
regenerated here from its input and must stand in the doc verbatim, so a changed message or
number fails this test instead of leaving the doc stale."""

import re
from pathlib import Path

import pytest

from taichi_dem.cli import main as cli
from taichi_dem.setup import memory

DOC = (Path(__file__).resolve().parents[1] / "docs" / "RELIABILITY.md").read_text()

SCENES = {
    "name": 'name = "../../x"\n',
    "dt": "[run]\ndt = 1e-300\n",
    "lid": '[run]\nsteps = 1\n[[walls]]\nwall = "top"\nposition = 0.3\n',
}


@pytest.mark.parametrize("case", sorted(SCENES))
def test_each_quoted_error_is_what_the_command_prints(case, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    Path("x.toml").write_text(SCENES[case])
    code = cli.main(["deposit", "--scene", "x.toml", "--out", "out", "--quiet"])
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert code == 2
    if case != "name":  # the doc quotes the bare message of these; the file prefix aside
        line = re.sub(r"^error: scene file 'x.toml': ", "error: ", line)
    assert line in DOC.splitlines(), f"docs/RELIABILITY.md is stale; the command prints:\n{line}"


def test_the_quoted_memory_refusal_is_what_check_memory_says():
    """The limit in the quote is that machine's MemAvailable: regenerated with the same one."""
    quoted = next(l for l in DOC.splitlines() if l.startswith("error: 20000000 disks need"))
    have = float(re.search(r"more than the ([0-9.]+) GB", quoted).group(1)) * 1e9
    with pytest.raises(Exception) as err:
        memory.check_memory(20_000_000, 7, "f64", available=have)
    assert f"error: {err.value}" == quoted
