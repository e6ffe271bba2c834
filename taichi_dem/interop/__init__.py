"""Moving runs between taichi_dem and other codes: the LAMMPS export (a production deck from
a scene) and the import of a LAMMPS run's dumps back into ``final.npz`` (docs/FORMATS.md)."""
