"""Stages (their tables are checked in test_config.py): an orifice off the floor refused
before Taichi starts, and a tiny silo run in two stages, interrupted inside its discharge
stage and resumed: the discharge table is complete and monotone, and the disks counted out
are the disks parked below the floor."""

import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest
import taichi as ti

from taichi_dem import config
from taichi_dem.config import from_dict, preset
from taichi_dem.core.errors import ConfigError
from taichi_dem.files import io

ROOT = Path(__file__).resolve().parents[1]

FILL = {"name": "fill", "steps": 30_000}
DRAIN = {"name": "discharge", "steps": 20_000, "orifice_diameters": 8}


def test_an_orifice_off_the_floor_is_refused_before_taichi_starts():
    from taichi_dem.runs.deposition import Options, preflight

    cfg = from_dict({"preset": "small", "stages": [{"name": "a", "steps": 3,
                                                    "orifice_diameters": 40.0}]})
    with pytest.raises(ConfigError, match=r"stages\[a\].orifice_diameters.*on the floor"):
        preflight(cfg, Options())


# -- a tiny silo in two stages --------------------------------------------------------------

@pytest.fixture(scope="module")
def silo(tmp_path_factory):
    """The small preset's disks (no new kernel shapes), 30,000 steps of fill, then 20,000
    through a slot 8 mean diameters wide; SIGINT at the first checkpoint inside the
    discharge, then --resume."""
    from taichi_dem.runs.deposition import Options, deposit

    out = tmp_path_factory.mktemp("silo")
    cfg = preset("small").replace(run={"frames": 0}, stages=[FILL, DRAIN],
                                  numerics={"mode": "serial"})
    messages = []

    def log(msg):
        messages.append(msg)
        if msg.startswith("checkpoint at step 40000"):  # 10,000 steps into the discharge
            os.kill(os.getpid(), signal.SIGINT)

    opts = Options(threads=2, progress=False, checkpoint_every=10_000)
    try:
        first = deposit(cfg, out, opts, log=log)
        ck = io.load_checkpoint(out / "checkpoint.npz")
        second = deposit(None, out, opts, resume=True, log=log)
        end = io.load_checkpoint(out / "checkpoint.npz")
    finally:
        ti.reset()
    return {"first": first, "second": second, "stopped": io.extra_of(ck), "end": end,
            "messages": messages, "out": out, "n": cfg.packing.n_columns * cfg.packing.n_rows}


def test_the_run_stopped_inside_the_discharge_and_resumed_there(silo):
    assert silo["first"]["interrupted"] and silo["first"]["steps"] == 40_000
    stopped = silo["stopped"]
    assert stopped["stage_index"] == 1 and stopped["stage_started"]
    assert stopped["stage_start_step"] == 30_000
    second = silo["second"]
    assert not second["interrupted"] and second["steps"] == 50_000
    assert [s["name"] for s in second["stages"]] == ["fill", "discharge"]
    assert [s["ended_by"] for s in second["stages"]] == ["steps", "steps"]
    log = "\n".join(silo["messages"])
    for name in ("fill", "discharge"):
        assert f"'{name}' starts" in log and f"'{name}' ends" in log
    assert log.count("'discharge' starts") == 1  # the resume did not start it again
    assert json.loads((silo["out"] / "summary.json").read_text())["stages"] == second["stages"]


def test_discharge_table_is_monotone_and_counts_the_parked_disks(silo):
    rows = np.genfromtxt(silo["out"] / "discharge.csv", delimiter=",", names=True,
                         dtype=None, encoding="utf-8")
    assert set(rows["stage"]) == {"discharge"}
    np.testing.assert_array_equal(rows["step"], np.arange(30_000, 50_001, 1_000))
    assert rows["disks_out"][0] == 0 and np.all(np.diff(rows["disks_out"]) >= 0)
    assert np.all(np.diff(rows["mass_out_kg"]) >= 0)
    end = silo["end"]
    active = io.field_by_id(end, "state.active")
    parked = np.flatnonzero(active == 0)
    out = int(rows["disks_out"][-1])
    assert out > 10 and out == len(parked) == silo["second"]["stages"][1]["disks_out"]
    # Each parked disk left through the slot: its centre below the floor, inside the gap.
    box_w = float(end["box"][0])
    lo, hi = end[io.FIELD_PREFIX + "walls.gap_lo"][2], end[io.FIELD_PREFIX + "walls.gap_hi"][2]
    assert hi - lo == pytest.approx(8 * 2 * np.mean(end["radius"]))
    assert 0.5 * (lo + hi) == pytest.approx(0.5 * box_w)
    x, y = end["pos"][parked].T
    assert np.all(y < 0) and np.all((x > lo) & (x < hi))
    assert np.count_nonzero(end["pos"][active == 1, 1] < 0) == 0
    mass = io.field_by_id(end, "props.mass")
    assert rows["mass_out_kg"][-1] == pytest.approx(mass[parked].sum(), rel=1e-8)  # 9 digits
    final = io.load_state(silo["out"] / "final.npz")
    assert len(final["pos"]) == silo["n"] - out


def test_deposit_refuses_run_overrides_of_a_staged_scene(tmp_path, capsys):
    from taichi_dem.cli import main

    scene = tmp_path / "staged.toml"
    scene.write_text('preset = "small"\n[[stages]]\nname = "fill"\nsteps = 10\n')
    code = main.main(["deposit", "--scene", str(scene), "--steps", "5", "--out",
                      str(tmp_path / "run"), "-q"])
    assert code == 2 and "has [[stages]]" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_beverloo_study_needs_a_fill_and_a_discharge_stage():
    from taichi_dem.study.beverloo import stages_of

    with pytest.raises(ConfigError, match="needs \\[\\[stages\\]\\]"):
        stages_of(preset("small"))
    closed = preset("small").replace(stages=[FILL, {"name": "wait", "steps": 5}])
    with pytest.raises(ConfigError, match="no stage after the first opens an orifice"):
        stages_of(closed)
    fill, drain = stages_of(preset("small").replace(stages=[FILL, DRAIN]))
    assert (fill.name, drain.orifice_diameters) == ("fill", 8.0)
    example = config.load_toml(ROOT / "examples" / "silo.toml")
    assert [s.name for s in stages_of(example)] == ["fill", "discharge"]


def test_rates_of_several_fills_combine_by_inverse_variance():
    from taichi_dem.analysis.discharge import FlowRate
    from taichi_dem.study.beverloo import Discharge, combine

    def run(rate, err, clogged=False):
        ok = not clogged
        return Discharge(6.0, 0.1, FlowRate(rate, err, 0.1, 1.0, ok, 400 if ok else 40),
                         clogged, 500, 2.0, 10.0)

    both = combine([run(0.50, 0.01), run(0.52, 0.02)])
    assert both.rate.rate == pytest.approx((0.50 / 1e-4 + 0.52 / 4e-4) / (1e4 + 2.5e3))
    assert both.rate.err == pytest.approx((1e4 + 2.5e3) ** -0.5)  # consistent: not widened
    far = combine([run(0.50, 0.01), run(0.60, 0.01)])  # 7 sigma apart: widened by the scatter
    assert far.rate.err == pytest.approx(0.01 / 2**0.5 * (0.05**2 * 2 / 1e-4) ** 0.5)
    assert combine([run(0.5, 0.01), run(float("nan"), float("nan"), True)]).rate.rate == 0.5
    assert combine([run(float("nan"), float("nan"), True)] * 2).clogged
