#!/usr/bin/env python3
"""The interactive DEM window: the pile live, with its force chains, under your mouse.

    taichi-dem interactive                         # the small scene, GGUI window
    taichi-dem interactive --scene paper --arch gpu
    taichi-dem interactive --offscreen --frames 60 --script demo.txt --screenshot shot.png

Keys, mouse and sliders: the on-screen help panel (h), or docs/INTERACTIVE.md. The window is
Taichi GGUI (needs Vulkan; `mesa-vulkan-drivers` gives a software one); where Vulkan is
missing the legacy ti.GUI window (X11 only) is used instead. With no display at all, use
--offscreen for scripted frames, or `taichi-dem deposit` for headless movies.

Exit status: 0 done; 2 bad input (a --script that is not there included); 3 a run-time
guard stopped the simulation; 4 no display, or a file (--script, --screenshot) could not be
read or written.
"""

from __future__ import annotations

import os
import sys

from ..config import load_scene
from ..core.errors import ConfigError
from . import EXIT_INPUT, EXIT_OK, EXIT_SYSTEM, runlog

HELP = "the live window: the pile, its force chains, mouse and sliders"
SCRIPT_HINT = "a text file of FRAME ACTION ARGS lines: docs/INTERACTIVE.md"

NO_DISPLAY = ("no display: DISPLAY (X11) and WAYLAND_DISPLAY are unset, so no window can "
              "open. For scripted frames without a display use --offscreen (with --frames, "
              "--script, --screenshot), run under a virtual display (xvfb-run -s '-screen 0 "
              "1280x1024x24' taichi-dem interactive ...), or make headless movies with "
              "taichi-dem deposit (e.g. taichi-dem deposit --scene small --renderer ggui)")


def configure(p) -> None:
    """The window's own options (--scene, --arch, --precision, --threads: cli.main)."""
    p.add_argument("--spare", type=int, default=None,
                   help="parked slots to pour into (default: max(128, N/4))")
    p.add_argument("--steps-per-frame", type=int, default=None,
                   help="simulation steps per drawn frame (default: about 30 ms of work)")
    p.add_argument("--size", default="1280x800", help="window size WxH, pixels")
    p.add_argument("--window", default="auto", choices=("auto", "ggui", "legacy", "offscreen"),
                   help="auto: GGUI, else ti.GUI where Vulkan is missing")
    p.add_argument("--offscreen", action="store_true", help="same as --window offscreen")
    p.add_argument("--advance", type=int, default=0, metavar="STEPS",
                   help="run this many steps before the first frame (start from a settled pile)")
    p.add_argument("--frames", type=int, default=None, help="stop after this many frames")
    p.add_argument("--script", default=None, help="scripted actions: FRAME ACTION ARGS lines")
    p.add_argument("--screenshot", default=None, help="write the last frame to this PNG")
    p.add_argument("--colour", default="size", choices=("size", "speed", "pressure"))
    p.add_argument("--overlay", action="store_true", help="start with the force chains on")
    p.add_argument("--out", default="out/interactive", help="folder for screenshots, movies")


def has_display() -> bool:
    if not sys.platform.startswith("linux"):
        return True  # macOS and Windows always have a desktop session
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def open_front(kind: str, ctl, res, log):
    """The window front end; 'auto' falls back from GGUI to ti.GUI where Vulkan is missing."""
    from taichi_dem.interactive.window import GGUIFront, LegacyFront
    from taichi_dem.render.ggui import VULKAN_PACKAGE, VulkanUnavailableError

    if kind == "offscreen":
        return GGUIFront(ctl, res, show=False)
    if kind == "legacy":
        return LegacyFront(ctl, res)
    try:
        return GGUIFront(ctl, res, show=True)
    except VulkanUnavailableError as exc:
        if kind == "ggui":
            raise ConfigError(str(exc)) from None
        log(f"{exc}.\nFalling back to the legacy ti.GUI window (X11 only; the same keys, "
            f"mouse and sliders, plainer drawing). For the GGUI window install "
            f"{VULKAN_PACKAGE}.")
        return LegacyFront(ctl, res)


def main(args) -> int:
    """Errors raise (ConfigError, SimulationError, OSError): cli.main maps them to codes."""
    log = runlog.log_function()
    kind = "offscreen" if args.offscreen else args.window
    if kind != "offscreen" and not has_display():
        runlog.logger().error(NO_DISPLAY)
        return EXIT_SYSTEM
    try:
        res = tuple(int(v) for v in args.size.lower().split("x"))
        if len(res) != 2 or min(res) < 200:
            raise ValueError
    except ValueError:
        runlog.logger().error(f"--size {args.size!r}: expected WxH, each at least 200 pixels")
        return EXIT_INPUT
    from ..interactive.controller import check_scene

    cfg = load_scene(args.scene or "small")
    check_scene(cfg)  # before Taichi is imported: a refused scene prints one line, no banner
    from ..engine.backend import runtime
    from ..files.io import require_input
    from ..interactive import Controller
    from ..interactive.window import read_script, run

    script = (read_script(require_input(args.script, "--script", fix=SCRIPT_HINT).read_text())
              if args.script else None)
    rt = runtime.init(args.arch, args.precision, args.threads)
    ctl = Controller(cfg, rt, spare=args.spare, steps_per_frame=args.steps_per_frame,
                     out_dir=args.out, log=log)
    ctl.colour_mode, ctl.overlay = args.colour, args.overlay
    if args.advance > 0:
        log(f"advancing {args.advance} steps first ...")
        ctl.sim.run(args.advance, progress=not (args.quiet or args.no_progress))
    log(f"{cfg.name}: {ctl.n_scene} disks (+{ctl.spare} to pour), {ctl.steps_per_frame} "
        f"steps/frame, simulation on {rt.arch}, {ctl.sim.mode} mode")
    front = open_front(kind, ctl, res, log)
    log(f"window: {type(front).__name__}{' (offscreen)' if kind == 'offscreen' else ''}")
    stats = run(ctl, front, frames=args.frames, script=script, screenshot=args.screenshot)
    log(f"frames={stats['frames']} wall_s={stats['wall_s']:.2f} "
        f"frames_per_s={stats['frames_per_s']:.2f} steps_per_s={stats['steps_per_s']:.0f} "
        f"n={stats['n']} steps={stats['steps']}" + (f" message={stats['message']!r}"
                                                   if stats["message"] else ""))
    if args.screenshot:
        log(f"screenshot: {args.screenshot}")
    return EXIT_OK

