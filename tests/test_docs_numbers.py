"""The numbers README.md and docs/ quote from the cheap runs are what those runs give now
(taichi_dem.study.docs_numbers, issue 27 item 8): the README's first command's deposition
(the ``small`` preset, 120,000 steps, seed 0, serial, compiled as production runs are, about
5 s warm) and the lattice checks of docs/MODELS.md (NumPy, under a second). A stale quote
fails with its file, line, the quoted and the regenerated text; ``python -m
taichi_dem.study.docs_numbers --write`` rewrites it. The paper scene's numbers are the
expensive part (``--expensive``), not run here."""

import pytest

from taichi_dem.study import docs_numbers as dn

from .helpers import production_compile


@pytest.fixture(scope="module")
def values():
    import taichi as ti

    from taichi_dem.engine.backend import runtime

    with production_compile():
        rt = runtime.init("cpu", "f64", threads=2)
    try:
        return dn.compute(dn.CHEAP, rt)
    finally:
        ti.reset()


def test_every_cheap_quote_is_what_its_run_gives(values):
    checked = [q for q in dn.QUOTES if q.sources <= set(dn.CHEAP)]
    assert len(checked) >= 15  # the registry did not lose its cheap quotes
    stale = dn.check(values)
    assert not stale, ("stale quotes (python -m taichi_dem.study.docs_numbers --write):\n"
                       + "\n".join(map(str, stale)))


def test_a_reflowed_quote_matches_and_a_stale_one_is_reported_where_it_stands():
    quote = dn.q("X.md", "| run | {} | {} |", "s.n", dn.integer, "s.phi", dn.fixed(4))
    text = "intro\n\n| run | 633 |\n0.8121 |\n"  # the row broken over a line
    stale = dn.check({"s.n": 633, "s.phi": 0.81417}, quotes=[quote], texts={"X.md": text})
    assert [(s.line, s.key, s.quoted, s.regenerated) for s in stale] == [
        (4, "s.phi", "0.8121", "0.8142")]
    new = dn.rewrite(text, "X.md", {"s.n": 633, "s.phi": 0.81417}, quotes=[quote])
    assert new == "intro\n\n| run | 633 |\n0.8142 |\n"
    assert not dn.check({"s.n": 633, "s.phi": 0.81417}, quotes=[quote], texts={"X.md": new})


def test_a_quote_whose_phrase_is_gone_or_doubled_is_an_error():
    quote = dn.q("X.md", "gave {} contacts", "s.n", dn.integer)
    for text in ("no such phrase", "gave 1 contacts; gave 2 contacts"):
        with pytest.raises(LookupError, match="must occur once"):
            dn.check({"s.n": 1}, quotes=[quote], texts={"X.md": text})


def test_formats():
    assert dn.sci1(-0.01203) == "-1.2e-2" and dn.sci1(2.1e-3) == "2.1e-3"
    assert dn.signed(4)(0.00343) == "+0.0034" and dn.grouped(6016) == "6,016"


def test_an_ensemble_row_that_moved_is_reported_beside_the_docs_row():
    tables = ("| | beta | D |\n|---|---|---|\n| DEM (8) | 1.258 +- 0.126 | 1.694 |\n"
              "| q-model (10) | 1.176 +- 0.080 | 1.762 |\n")
    doc = ("text\n\n| | beta | D |\n|---|---|---|\n| DEM (8) | 1.258 +- 0.126 | 1.694 |\n"
           "| q-model (10) | 1.176 +- 0.081 | 1.762 |\n")
    assert dn.table_rows(tables) == ["| DEM (8) | 1.258 +- 0.126 | 1.694 |",
                                     "| q-model (10) | 1.176 +- 0.080 | 1.762 |"]
    (row,) = dn.stale_rows(tables, doc, "X.md")
    assert "0.080" in row.splitlines()[0] and "0.081" in row.splitlines()[1]
    assert not dn.stale_rows(tables, tables, "X.md")


def test_the_main_table_rows_are_written_as_docs_models_writes_them():
    cell = {"mean": 0.0071, "std": 0.0342, "n": 8}
    u = {k: {c: dict(cell) for c, _ in dn.MAIN_COLUMNS} for k in dn.MAIN_LABELS}
    t = {k: {c: 13.27 for c, _ in dn.MAIN_COLUMNS} for k in dn.MAIN_T}
    rows = dn.main_table_rows({"uncertainty": u, "dem_vs_model_t": t})
    assert rows[0] == ("| DEM (8) | 0.007 +- 0.034 | 0.007 +- 0.034 | 0.007 +- 0.034 | "
                       "0.007 +- 0.034 | 0.007 +- 0.034 | +0.007 +- 0.034 | +0.007 +- 0.034 | "
                       "0.007 +- 0.034 | 0.01 +- 0.03 |")
    assert rows[-1] == "| t, DEM vs alpha | " + " | ".join(["13.3"] * 9) + " |"


def test_a_write_that_reruns_no_ensemble_keeps_their_tables_with_their_date():
    """docs/numbers_expensive.md: the ensembles take hours, so a write of the other expensive
    sources carries their sections over, dated by the write that ran them (and that date
    survives a second carry-over); an ensemble that is rerun is not kept."""
    old = dn.expensive_table({}, {"small8": "| DEM (8) | 1.0 |"}, "2026-01-02 03:04 UTC, X")
    kept = dn.kept_sections(old, rerun=set())
    assert set(kept) == {"small8"} and kept["small8"][0] == "2026-01-02 03:04 UTC"
    assert "| DEM (8) | 1.0 |" in kept["small8"][1]
    again = dn.expensive_table({}, {}, "2026-02-03 04:05 UTC, Y", kept)
    assert "(kept from the write of 2026-01-02 03:04 UTC)" in again
    assert dn.kept_sections(again, set())["small8"][0] == "2026-01-02 03:04 UTC"
    assert dn.kept_sections(old, rerun={"small8"}) == {}


def test_the_docs_commands_are_the_runs_the_expensive_sources_make():
    """The inline commands README.md and docs/GALLERY.md give for the 3D LAMMPS cross-check
    and the biaxial runs are the ones docs_numbers runs (its sources would regenerate other
    runs' numbers otherwise)."""
    def flat(path):
        return " ".join((dn.ROOT / path).read_text().split())

    readme, gallery = flat("README.md"), flat("docs/GALLERY.md")
    x = dn.LAMMPS3D
    assert (f"python -m taichi_dem.study.lammps_crosscheck --scene {x['scene']} --seeds "
            f"{','.join(map(str, x['seeds']))} --steps {x['steps']}") in readme
    seeds = ",".join(map(str, dn.BIAXIAL_SEEDS))
    assert f"`taichi-dem biaxial --out out/biaxial --seeds {seeds}`" in gallery
    assert f"`taichi-dem biaxial --mu M --dense-only --seeds {seeds}`" in gallery
    dense = [mu for sample, mu in dn.BIAXIAL_RUNS.values() if sample == "dense"]
    assert "| mu | " + " | ".join(f"{mu:g}" for mu in sorted(dense)) + " |" in gallery
