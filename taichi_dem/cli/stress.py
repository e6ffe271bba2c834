#!/usr/bin/env python3
"""Stress, fabric and (for a column) Janssen's law of a settled state.

    python apps/stress.py --state out/paper/final.npz --out out/paper_stress
    python apps/stress.py --state out/janssen/final.npz --out out/janssen --janssen

Reads a final.npz (docs/FORMATS.md: taichi_dem's, or a LAMMPS state imported into it) and
writes into --out: stress_maps.png (the coarse-grained sigma_yy, sigma_xx, sigma_xy),
stress_depth.png (width-averaged sigma_yy and sigma_xx against depth with the hydrostatic
line rho_b g (H - y), K(z) = sigma_xx / sigma_yy, fabric anisotropy by depth), with
--janssen janssen.png (sigma_v(z), Janssen's fit, the hydrostatic line), and stress.json
(every number; definitions in docs/ANALYSIS.md). Exit status: 0 done, 2 bad input, 4 a
file error.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a clone, uninstalled

from taichi_dem.errors import ConfigError  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--state", required=True, help="a final.npz")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--janssen", action="store_true", help="also fit Janssen's law (a column)")
    p.add_argument("--width", type=float, default=1.0, help="kernel sd, mean diameters")
    p.add_argument("--spacing", type=float, default=0.5, help="map grid step, mean diameters")
    args = p.parse_args(argv)
    try:
        from taichi_dem import io
        from taichi_dem.render.stress import write_stress_report

        if not (args.width > 0 and args.spacing > 0):
            raise ConfigError(f"--width {args.width} and --spacing {args.spacing}: must be > 0")
        state = io.load_state(args.state)
        Path(args.out).mkdir(parents=True, exist_ok=True)
        report = write_stress_report(state, args.out, janssen=args.janssen, width=args.width,
                                     spacing=args.spacing)
    except (ConfigError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 4
    j = report.get("janssen")
    print(f"K bulk {report['k_bulk']:.3f}, fabric anisotropy {report['fabric_anisotropy']:.3f}, "
          f"side walls carry {100 * report['side_wall_share']:.1f} % of the weight"
          + (f"; Janssen K {j['k_fit']:.3f} (mobilised friction {j['wall_friction_mobilised']:.3f}:"
             f" K {j['k_fit_mobilised']:.3f}), K direct {j['k_direct']:.3f}" if j else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
