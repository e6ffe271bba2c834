"""The interactive window: events become Controller calls, the controller's view is drawn.

Three front ends share one event mapping (:class:`Input`) and one frame loop (:func:`run`):

- ``ggui``: Taichi GGUI (Vulkan; a software Vulkan will do), help panel and sliders by ImGui;
- ``legacy``: the old ``ti.GUI`` (X11 only), for machines without Vulkan;
- ``offscreen``: GGUI with ``show_window=False``: no display at all, for scripted runs.

A script (``--script``) replays actions at given frames through the same :class:`Input` as
real events, so a test drives the window exactly as a user would, minus the pointing.
"""

from __future__ import annotations

import shlex
import textwrap
import time
from pathlib import Path

import numpy as np

from ..core.errors import ConfigError
from ..render import ggui
from .controller import Controller

TILT_STEP = 5.0  # degrees per arrow key
POUR_EVERY = 6  # frames between pours while the button is held on empty space
# (key, what it does): the help panel and docs/INTERACTIVE.md list these.
KEYS = (
    ("space", "pause / resume"),
    ("n", "one frame of steps (pauses)"),
    ("r", "reset the disks (settings kept)"),
    ("= / -", "steps per frame x2 / /2"),
    ("f", "force chains on / off"),
    ("c", "colour: size, speed, pressure"),
    ("o", "open / close the floor orifice"),
    ("left/right", f"tilt gravity -{TILT_STEP:g} / +{TILT_STEP:g} deg"),
    ("p", "screenshot (PNG in --out)"),
    ("m", "record a movie on / off (mp4)"),
    ("h", "hide / show this help"),
    ("esc", "quit"),
)
MOUSE = (("LMB disk", "drag it with a spring"),
         ("LMB empty", "pour disks (hold: keep pouring)"))
SLIDERS = (("friction", 0.0, 1.0), ("restitution", 0.05, 1.0), ("tilt", -90.0, 90.0),
           ("steps/frame", 1, 2000))
# Key names as GGUI and ti.GUI report them -> Input method.
KEYMAP = {" ": "toggle_pause", "n": "single_step", "r": "reset", "=": "faster", "+": "faster",
          "-": "slower", "f": "toggle_overlay", "c": "cycle_colour", "o": "toggle_orifice",
          "Left": "tilt_left", "Right": "tilt_right", "p": "screenshot",
          "m": "toggle_recording", "h": "toggle_help", "Escape": "quit", "WMClose": "quit"}
PANEL_PX, STATUS_PX = 360, 22
CHARS_PER_LINE = 44  # of the panel's default ImGui font


class Input:
    """What the user asked for, mapped onto the controller; no window here.

    Mouse policy: a press on a disk grabs it (the spring follows the cursor until release);
    a press on empty space pours there, and keeps pouring every POUR_EVERY frames while held.
    """

    def __init__(self, ctl: Controller):
        self.ctl = ctl
        self.mode, self.cursor, self._since_pour = None, None, 0
        self.pointer = "mouse"  # who moves the cursor while a button is held: mouse or script
        self.help, self.quit_requested, self.shots = True, False, []

    # keys
    def key(self, name: str) -> bool:
        """Act on a key (GGUI / ti.GUI name, or 'space'); False if the key means nothing."""
        method = KEYMAP.get({"space": " ", "esc": "Escape"}.get(name, name))
        if method is None:
            return False
        getattr(self, method)()
        return True

    def toggle_pause(self):
        self.ctl.toggle_pause()

    def single_step(self):
        self.ctl.single_step()

    def reset(self):
        self.ctl.reset()

    def faster(self):
        self.ctl.faster()

    def slower(self):
        self.ctl.slower()

    def toggle_overlay(self):
        self.ctl.toggle_overlay()

    def cycle_colour(self):
        self.ctl.cycle_colour()

    def toggle_orifice(self):
        self.ctl.toggle_orifice()

    def tilt_left(self):
        self.ctl.set_tilt(self.ctl.tilt - TILT_STEP)

    def tilt_right(self):
        self.ctl.set_tilt(self.ctl.tilt + TILT_STEP)

    def screenshot(self, path=None):
        self.shots.append(Path(path) if path else self.ctl.screenshot_path())

    def toggle_recording(self):
        self.ctl.toggle_recording()

    def toggle_help(self):
        self.help = not self.help

    def quit(self):
        self.quit_requested = True

    # sliders
    def set(self, name: str, value: float) -> None:
        setters = {"friction": self.ctl.set_friction, "restitution": self.ctl.set_restitution,
                   "tilt": self.ctl.set_tilt, "steps/frame": self.ctl.set_steps_per_frame,
                   "steps": self.ctl.set_steps_per_frame}
        if name not in setters:
            raise ConfigError(f"unknown setting {name!r}; known: {', '.join(setters)}")
        setters[name](value)

    # mouse, in world coordinates (m)
    def press(self, xy, pointer: str = "mouse") -> None:
        self.pointer = pointer
        self.cursor = tuple(float(c) for c in xy)
        if self.ctl.grab(*self.cursor) is not None:
            self.mode = "drag"
        else:
            self.mode, self._since_pour = "pour", 0
            self.ctl.pour(*self.cursor)

    def move(self, xy) -> None:
        self.cursor = tuple(float(c) for c in xy)
        if self.mode == "drag":
            self.ctl.drag_to(*self.cursor)

    def release(self) -> None:
        if self.mode == "drag":
            self.ctl.release()
        self.mode = None

    def tick(self) -> None:
        """Once per frame: the pour stream while the button is held on empty space."""
        if self.mode == "pour":
            self._since_pour += 1
            if self._since_pour >= POUR_EVERY:
                self._since_pour = 0
                self.ctl.pour(*self.cursor)


def read_script(text: str) -> dict[int, list[list[str]]]:
    """``FRAME ACTION ARGS...`` per line (# comments). Actions: ``key NAME``, ``press X Y``,
    ``move X Y`` (metres), ``release``, ``set NAME VALUE``, ``screenshot PATH``."""
    actions: dict[int, list[list[str]]] = {}
    arity = {"key": 1, "press": 2, "move": 2, "release": 0, "set": 2, "screenshot": 1}
    for number, line in enumerate(text.splitlines(), 1):
        words = shlex.split(line, comments=True)
        if not words:
            continue
        if len(words) < 2 or not words[0].isdigit() or words[1] not in arity \
                or len(words) != 2 + arity[words[1]]:
            raise ConfigError(f"script line {number}: {line.strip()!r}: expected FRAME ACTION "
                              f"ARGS with ACTION one of {', '.join(arity)} "
                              f"(e.g. '10 press 0.2 0.05', '12 key f', '20 set tilt 15')")
        actions.setdefault(int(words[0]), []).append(words[1:])
    return actions


def apply_action(inp: Input, words: list[str]) -> None:
    name, args = words[0], words[1:]
    if name == "key":
        if not inp.key(args[0]):
            raise ConfigError(f"script: unknown key {args[0]!r}; known: {', '.join(KEYMAP)}")
    elif name == "press":
        inp.press((float(args[0]), float(args[1])), pointer="script")
    elif name == "move":
        inp.move((float(args[0]), float(args[1])))
    elif name == "release":
        inp.release()
    elif name == "set":
        inp.set(args[0], float(args[1]))
    elif name == "screenshot":
        inp.screenshot(args[0])


def help_lines() -> list[str]:
    lines = [f"{k:<11}{what}" for k, what in KEYS]
    lines += [f"{m:<11}{what}" for m, what in MOUSE]
    return lines


def _wrap(text: str) -> list[str]:
    return textwrap.wrap(text, CHARS_PER_LINE) if text else []


def _legend(ctl: Controller, view: dict) -> str:
    unit = {"size": "m (radius)", "speed": "m/s", "pressure": "N/m"}[ctl.colour_mode]
    return (f"colour: {ctl.colour_mode} {view['vmin']:.3g} - {view['vmax']:.3g} {unit}"
            f"{'; chains: width ~ |F|' if ctl.overlay else ''}")


class GGUIFront:
    """GGUI window (``show=True``) or offscreen (``show=False``)."""

    def __init__(self, ctl: Controller, res=(1280, 800), show: bool = True):
        self.res, self.show = tuple(int(r) + int(r) % 2 for r in res), show
        self.window = ggui.open_window("taichi_dem interactive", self.res, show=show)
        self.canvas = self.window.get_canvas()
        self.layer = ggui.DiskLayer(ctl.sim.n)
        self._spring = ti_vertices(2)
        viewport = (PANEL_PX, STATUS_PX, self.res[0] - PANEL_PX, self.res[1] - STATUS_PX)
        self.view = ggui.box_view(self.res, ctl.box, viewport)

    @property
    def running(self) -> bool:
        return self.window.running

    def poll(self, inp: Input) -> None:
        if not self.show:
            return
        import taichi as ti

        u, v = self.window.get_cursor_pos()
        in_box = u * self.res[0] > PANEL_PX and v * self.res[1] > STATUS_PX
        for e in self.window.get_events():
            if e.key == ti.ui.LMB:
                if e.type == ti.ui.PRESS and in_box:
                    inp.press(self.view.to_world((u, v)))
                elif e.type == ti.ui.RELEASE:
                    inp.release()
            elif e.type == ti.ui.PRESS:
                inp.key(e.key)
        if inp.mode is not None and inp.pointer == "mouse":
            inp.move(self.view.to_world((u, v)))

    def draw(self, ctl: Controller, inp: Input, view: dict, status) -> None:
        rgb = ggui.colour_map(view["values"], view["vmin"], view["vmax"])
        self.layer.draw(self.canvas, self.view, view["box"], view["pos"], view["radius"], rgb,
                        segments=view["segments"], orifice=view["orifice"])
        with ggui.quiet_taichi():
            if view["spring"] is not None:
                self._spring.from_numpy(self.view.to_canvas(np.stack(view["spring"]))
                                        .astype(np.float32))
                self.canvas.lines(self._spring, width=0.003, color=(0.85, 0.1, 0.1))
            self._panel(ctl, inp, view)
            # The status line is the title of a window with no body (ImGui's "###" keeps its id).
            h = self.res[1]
            with self.window.get_gui().sub_window(f"{status.line()}###status", 0.0,
                                                  1.0 - STATUS_PX / h, 1.0, STATUS_PX / h):
                pass

    def _panel(self, ctl: Controller, inp: Input, view: dict) -> None:
        w, h = self.res
        with self.window.get_gui().sub_window("taichi_dem: help (h)", 0.0, 0.0, PANEL_PX / w,
                                              1.0 - STATUS_PX / h) as panel:
            for line in (help_lines() if inp.help else ["h: show the help"]):
                panel.text(line)
            values = {"friction": ctl.friction, "restitution": ctl.restitution,
                      "tilt": ctl.tilt, "steps/frame": ctl.steps_per_frame}
            for name, lo, hi in SLIDERS:
                if isinstance(lo, int):
                    new = panel.slider_int(name, int(values[name]), lo, hi)
                else:
                    new = panel.slider_float(name, float(values[name]), lo, hi)
                if abs(new - values[name]) > 1e-6:  # ImGui holds f32
                    inp.set(name, new)
            for line in _wrap(_legend(ctl, view)) + _wrap(ctl.message):
                panel.text(line)

    def capture(self) -> np.ndarray:
        """This frame as (H, W, 3) uint8 (offscreen: this ends the frame)."""
        return ggui.image_from_buffer(self.window.get_image_buffer_as_numpy())

    def present(self, captured: bool) -> None:
        if self.show:
            self.window.show()
        elif not captured:  # offscreen, a frame is only finished by reading it
            self.window.get_image_buffer_as_numpy()

    def close(self) -> None:
        self.window.destroy()


def ti_vertices(n: int):
    import taichi as ti

    return ti.Vector.field(2, ti.f32, shape=n)


class LegacyFront:
    """The old ti.GUI (X11, no Vulkan): same keys and mouse, sliders as ti.GUI widgets,
    help as text. ``show=False`` draws without a window (ti.GUI's show_gui)."""

    def __init__(self, ctl: Controller, res=(1280, 800), show: bool = True):
        import taichi as ti

        self.res = tuple(int(r) + int(r) % 2 for r in res)
        self.gui = ti.GUI("taichi_dem interactive (ti.GUI)", res=self.res,
                          background_color=0xFFFFFF, show_gui=show)
        self.sliders = {name: self.gui.slider(name, lo, hi, 1 if isinstance(lo, int) else 0.01)
                        for name, lo, hi in SLIDERS}
        self._last = {}
        viewport = (PANEL_PX, STATUS_PX, self.res[0] - PANEL_PX, self.res[1] - STATUS_PX)
        self.view = ggui.box_view(self.res, ctl.box, viewport)

    @property
    def running(self) -> bool:
        return self.gui.running

    def poll(self, inp: Input) -> None:
        gui = self.gui
        u, v = gui.get_cursor_pos()
        for e in gui.get_events(gui.PRESS, gui.RELEASE):
            if e.key == gui.LMB:
                if e.type == gui.PRESS and u * self.res[0] > PANEL_PX:
                    inp.press(self.view.to_world((u, v)))
                elif e.type == gui.RELEASE:
                    inp.release()
            elif e.type == gui.PRESS:
                inp.key(e.key)
        if inp.mode is not None and inp.pointer == "mouse":
            inp.move(self.view.to_world((u, v)))
        values = {"friction": inp.ctl.friction, "restitution": inp.ctl.restitution,
                  "tilt": inp.ctl.tilt, "steps/frame": inp.ctl.steps_per_frame}
        for name, widget in self.sliders.items():  # a moved slider wins, else show the value
            if name in self._last and abs(widget.value - self._last[name]) > 1e-6:
                inp.set(name, widget.value)
            else:
                widget.value = values[name]
            self._last[name] = widget.value

    def draw(self, ctl: Controller, inp: Input, view: dict, status) -> None:
        gui, vw = self.gui, self.view
        rgb = ggui.colour_map(view["values"], view["vmin"], view["vmax"])
        if view["segments"] is not None:
            rgb = rgb + ggui.OVERLAY_FADE * (1.0 - rgb)
        if len(view["pos"]):
            gui.circles(vw.to_canvas(view["pos"]), radius=view["radius"] * vw.scale,
                        color=_hex(rgb))
        if view["segments"] is not None and len(view["segments"][2]):
            p0, p1, f = view["segments"]
            width = ggui.chain_widths(f, ggui.CHAIN_WIDTH_OF_DIAMETER * 2 * ctl.r_min * vw.scale)
            # ti.GUI's line "radius" is half the drawn width.
            gui.lines(vw.to_canvas(p0), vw.to_canvas(p1), radius=width / 2, color=0x0D0D0D)
        w, h = view["box"]
        gaps = [(0.0, w)] if view["orifice"] is None else [(0.0, view["orifice"][0]),
                                                           (view["orifice"][1], w)]
        ends = [((0, h), (0, 0)), ((w, 0), (w, h))] + [((a, 0), (b, 0)) for a, b in gaps]
        a = vw.to_canvas(np.array([e[0] for e in ends], float))
        b = vw.to_canvas(np.array([e[1] for e in ends], float))
        gui.lines(a, b, radius=ggui.WALL_PX / 2, color=0x262626)
        if view["spring"] is not None:
            s = vw.to_canvas(np.stack(view["spring"]))
            gui.line(s[0], s[1], radius=1.5, color=0xD91A1A)
        lines = (help_lines() if inp.help else ["h: show the help"]) + \
            _wrap(_legend(ctl, view)) + _wrap(ctl.message)
        for k, line in enumerate(lines):
            gui.text(line, (0.005, 0.99 - k * 18 / self.res[1]), font_size=14, color=0x202020)
        gui.text(status.line(), (0.005, STATUS_PX / self.res[1]), font_size=14, color=0x000000)

    def capture(self) -> np.ndarray:
        return ggui.image_from_buffer(self.gui.get_image())

    def present(self, captured: bool) -> None:
        self.gui.show()

    def close(self) -> None:
        self.gui.close()


def _hex(rgb: np.ndarray) -> np.ndarray:
    c = np.clip(np.asarray(rgb) * 255 + 0.5, 0, 255).astype(np.uint32)
    return (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]


def run(ctl: Controller, front, frames: int | None = None, script=None,
        screenshot: str | Path | None = None) -> dict:
    """The frame loop: script actions, events, one controller frame, draw, outputs.

    Stops after ``frames`` frames (None: when the window closes or on Escape). Writes
    ``screenshot`` from the last frame. Returns frame count, wall time and mean rates
    (from frame 5 on, after the kernels compiled).
    """
    import imageio.v2 as imageio

    inp = Input(ctl)
    script = script or {}
    k, t_warm, step_warm = 0, None, 0
    start = time.perf_counter()
    try:
        while front.running and not inp.quit_requested and (frames is None or k < frames):
            for words in script.get(k, []):
                apply_action(inp, words)
            front.poll(inp)
            inp.tick()
            status = ctl.frame()
            view = ctl.view()
            front.draw(ctl, inp, view, status)
            last = frames is not None and k == frames - 1
            want = bool(inp.shots) or ctl.recording or (last and screenshot)
            image = front.capture() if want else None
            for path in inp.shots:
                Path(path).parent.mkdir(parents=True, exist_ok=True)
                imageio.imwrite(path, image)
            inp.shots.clear()
            if ctl.recording:
                ctl.add_movie_frame(image)
            if last and screenshot:
                Path(screenshot).parent.mkdir(parents=True, exist_ok=True)
                imageio.imwrite(screenshot, image)
            front.present(captured=want)
            k += 1
            if k == 5:
                t_warm, step_warm = time.perf_counter(), ctl.sim.step
    finally:
        ctl.close()
    end = time.perf_counter()
    warm = t_warm is not None and k > 5 and end > t_warm
    return {"frames": k, "wall_s": end - start,
            "frames_per_s": (k - 5) / (end - t_warm) if warm else float("nan"),
            "steps_per_s": (ctl.sim.step - step_warm) / (end - t_warm) if warm else float("nan"),
            "n": ctl.status().n, "steps": ctl.sim.step, "message": ctl.message}
