#!/usr/bin/env python3
"""Render one frame of a deposition's LAMMPS dumps with OVITO, offscreen (Tachyon: no GPU).

    python apps/render_trajectory_ovito.py out/small_frames/trajectory out/frame.png          # last
    python apps/render_trajectory_ovito.py out/small_frames/trajectory out/frame.png --frame 3

(From a pip install, ``taichi-dem examples DIR`` copies this script into DIR.)

Reads dump.particles.*.txt and, as bonds, dump.contacts.*.txt (docs/FORMATS.md), and draws
the disks seen from +z, coloured by the sum of the normal forces of their disk-disk contacts
(the net force of a resting disk is only its weight), semi-transparent so that the contact
lines show, each as wide as its normal force. Needs the ``ovito`` package (pip install
ovito); not run by the test suite (a render takes minutes on a busy 2-core machine).
"""

import argparse
import sys
from pathlib import Path

import numpy as np

CONTACT_COLUMNS = ["Particle Identifiers.1", "Particle Identifiers.2", "fn", "ft", "fx", "fy",
                   "bx", "by"]


def contact_load(frame, data):
    """OVITO modifier: per disk, the sum of the normal forces (>= 0) of its contacts."""
    b = data.particles.bonds
    load = np.zeros(data.particles.count)
    fn = np.maximum(b["fn"][...], 0.0)
    np.add.at(load, b.topology[:, 0], fn)
    np.add.at(load, b.topology[:, 1], fn)
    data.particles_.create_property("Contact Load", data=load)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("folder", type=Path, help="a run's trajectory/ folder")
    p.add_argument("png", help="image to write")
    p.add_argument("--frame", type=int, default=-1, help="frame index (default: the last)")
    p.add_argument("--size", type=int, nargs=2, default=(1000, 760), metavar=("W", "H"))
    args = p.parse_args(argv)
    try:
        from ovito.io import import_file
        from ovito.modifiers import (
            ColorCodingModifier,
            ComputePropertyModifier,
            LoadTrajectoryModifier,
        )
        from ovito.vis import ColorLegendOverlay, TachyonRenderer, TextLabelOverlay, Viewport
    except ImportError:
        print("error: this needs the ovito package (pip install ovito)", file=sys.stderr)
        return 2
    if not any(args.folder.glob("dump.particles.*.txt")):
        print(f"error: {args.folder} holds no dump.particles.*.txt (run apps/deposit.py with "
              f"--dump-every N)", file=sys.stderr)
        return 2
    pipe = import_file(str(args.folder / "dump.particles.*.txt"))
    load = LoadTrajectoryModifier()
    load.source.load(str(args.folder / "dump.contacts.*.txt"), columns=CONTACT_COLUMNS)
    pipe.modifiers.append(load)
    frame = args.frame % pipe.source.num_frames
    data = pipe.compute(frame)
    fn_max = max(float(np.max(data.particles.bonds["fn"][...], initial=0.0)), 1e-300)
    r_min = float(np.min(data.particles["Radius"][...]))
    pipe.modifiers.append(contact_load)
    pipe.modifiers.append(ComputePropertyModifier(output_property="Transparency",
                                                  expressions=["0.55"]))
    colour = ColorCodingModifier(property="Contact Load",
                                 gradient=ColorCodingModifier.Viridis())
    pipe.modifiers.append(colour)
    pipe.modifiers.append(ComputePropertyModifier(  # the strongest contact: 0.9 r_min wide
        operate_on="bonds", output_property="Width",
        expressions=[f"0.9 * {r_min} * max(fn, 0) / {fn_max}"]))
    pipe.modifiers.append(ComputePropertyModifier(operate_on="bonds", output_property="Color",
                                                  expressions=["0.75", "0.05", "0.05"]))
    pipe.source.data.cell.vis.enabled = False  # the box's empty upper part: zoom on the pile
    pipe.add_to_scene()
    data = pipe.compute(frame)
    vp = Viewport(type=Viewport.Type.Top)
    vp.zoom_all()
    vp.overlays.append(TextLabelOverlay(
        text=f"step {data.attributes['Timestep']}: {data.particles.count} disks, "
             f"{data.particles.bonds.count} contacts, line width ~ fn", font_size=0.025,
        text_color=(0, 0, 0), alignment=0x0020 | 0x0001))  # top left
    vp.overlays.append(ColorLegendOverlay(modifier=colour, title="sum of fn on a disk (N)",
                                          alignment=0x0002 | 0x0080, orientation=0x2,
                                          font_size=0.07, legend_size=0.5))  # right, vertical
    vp.render_image(size=tuple(args.size), filename=args.png, background=(1, 1, 1),
                    frame=frame, renderer=TachyonRenderer())
    print(f"{args.png}: frame {frame} of {pipe.source.num_frames} "
          f"(step {data.attributes['Timestep']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
