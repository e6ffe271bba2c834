"""Trajectories of a deposition for OVITO, LAMMPS and ParaView, and its thermo log.

NumPy in, files out; nothing here touches Taichi (the run loop hands snapshots over in
:mod:`taichi_dem.trajectory.recorder`). The files and their columns: docs/FORMATS.md.

- :mod:`.frame`: what a frame holds, derived from a snapshot (per-disk contact force, the
  contacts' normal and tangential parts and branch vectors);
- :mod:`.lammps_dump`: LAMMPS ``dump custom`` (disks) and ``dump local`` (contacts) text;
- :mod:`.vtk_xml`: VTK XML PolyData (``.vtp``) frames and their ``.pvd`` collection;
- :mod:`.thermo`: the thermo CSV and its settling plot;
- :mod:`.recorder`: the cadence, the files of a run, and trimming them on resume.
"""
