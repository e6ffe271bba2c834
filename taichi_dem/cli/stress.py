"""Stress, fabric and (for a column) Janssen's law of a settled state.

    taichi-dem stress --state out/paper/final.npz --out out/paper_stress
    taichi-dem stress --state out/janssen/final.npz --out out/janssen --janssen

Reads a final.npz (docs/FORMATS.md: taichi_dem's, or a LAMMPS state imported into it) and
writes into --out: stress_maps.png (the coarse-grained sigma_yy, sigma_xx, sigma_xy),
stress_depth.png (width-averaged sigma_yy and sigma_xx against depth with the hydrostatic
line rho_b g (H - y), K(z) = sigma_xx / sigma_yy, fabric anisotropy by depth), with
--janssen janssen.png (sigma_v(z), Janssen's fit, the hydrostatic line), and stress.json
(every number; definitions in docs/ANALYSIS.md). A 3D state (spheres) gets its slab
stresses (taichi_dem.analysis.slab_stress): stress_depth.png (sigma_zz, sigma_xx, sigma_yy in
slabs one mean diameter thick, with the static balance's sigma_zz) and stress.json. Exit
status: 0 done, 2 bad input, 4 a file error (cli.main maps the exceptions).
"""

from __future__ import annotations

from pathlib import Path

from ..core.errors import ConfigError
from . import EXIT_OK, runlog

HELP = "stress, fabric and Janssen's law of a settled state (final.npz, ours or LAMMPS's)"
STATE_HINT = ("give a final.npz: taichi-dem deposit writes one into its --out, taichi-dem "
              "import one from a LAMMPS run")


def configure(p) -> None:
    p.add_argument("--state", required=True, help="a final.npz")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--janssen", action="store_true", help="also fit Janssen's law (a column)")
    p.add_argument("--width", type=float, default=1.0, help="kernel sd, mean diameters")
    p.add_argument("--spacing", type=float, default=0.5, help="map grid step, mean diameters")


def main(args) -> int:
    from ..files import io
    from ..render.stress import write_stress_report

    if not (args.width > 0 and args.spacing > 0):
        raise ConfigError(f"--width {args.width} and --spacing {args.spacing}: must be > 0")
    state = io.load_state(io.require_input(args.state, "--state", fix=STATE_HINT))
    Path(args.out).mkdir(parents=True, exist_ok=True)
    runlog.use_folder(args.out)
    try:
        report = write_stress_report(state, args.out, janssen=args.janssen, width=args.width,
                                     spacing=args.spacing)
    except ValueError as exc:  # a state the analysis cannot use (no contacts, no weight)
        raise ConfigError(f"--state {args.state}: {exc}") from None
    if "slab_z_m" in report:  # a 3D state: its slab stresses
        zz = report["sigma_Pa"]
        runlog.log_function()(
            f"{len(zz)} slabs of {1e3 * report['slab_m']:.3g} mm: sigma_zz at the floor "
            f"{zz[0][2][2]:.4g} Pa, the static balance {report['sigma_zz_at_rest_Pa'][0]:.4g}"
            f" Pa (worst slab {100 * report['balance_worst_rel']:.2f} % of the floor's)")
        return EXIT_OK
    j = report.get("janssen")
    line = (f"K bulk {report['k_bulk']:.3f}, fabric anisotropy "
            f"{report['fabric_anisotropy']:.3f} (isotropic 95th percentile "
            f"{report['fabric_isotropic_95']:.3f}), by depth "
            + ", ".join(f"{b['anisotropy']:.3f}/{b['isotropic_95']:.3f}"
                        for b in report["fabric_by_depth"])
            + ", side walls carry "
            f"{100 * report['side_wall_share']:.1f} % of the weight")
    if j:
        line += (f"; Janssen K {j['k_fit']:.3f} (mobilised friction "
                 f"{j['wall_friction_mobilised']:.3f}: K {j['k_fit_mobilised']:.3f}), "
                 f"K direct {j['k_direct']:.3f}")
    runlog.log_function()(line)
    return EXIT_OK
