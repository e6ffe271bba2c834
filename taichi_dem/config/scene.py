"""The scene: :class:`SceneConfig` (every group together, checked across groups), reading
it from a dict or TOML, writing it back, and the presets."""

from __future__ import annotations

import dataclasses
import difflib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from ..core.errors import ConfigError
from ..core.sizes import scene_bound
from ..parts import LAW_FAMILIES, OPTIONAL, PARTS
from .checks import I32_MAX, _as_float, _check_name, _fail, _show
from .material import Material
from .packing import Packing
from .run import Model, Numerics, Output, Run
from .stages import Stage
from .walls import WallSpec

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

@dataclass(frozen=True)
class SceneConfig:
    """A whole scene. Build with a preset (:func:`preset`) or :func:`load_toml`."""

    name: str = "custom"
    material: Material = field(default_factory=Material)
    packing: Packing = field(default_factory=Packing)
    run: Run = field(default_factory=Run)
    numerics: Numerics = field(default_factory=Numerics)
    model: Model = field(default_factory=Model)
    output: Output = field(default_factory=Output)
    walls: tuple = ()  # of WallSpec: the walls that move ([[walls]] in TOML)
    stages: tuple[Stage, ...] = ()  # none: one stage of run.steps with run.settle_ke

    def __post_init__(self):
        _check_name("name", self.name)
        for key, cls in _GROUPS.items():
            if not isinstance(getattr(self, key), cls):
                _fail(key, getattr(self, key), f"must be a {cls.__name__} ([{key}] in TOML)")
        for key, cls in _ARRAYS.items():
            items = getattr(self, key)
            if not isinstance(items, tuple) or not all(isinstance(x, cls) for x in items):
                _fail(key, items, f"must be a tuple of {cls.__name__} ([[{key}]] in TOML)")
        if isinstance(self.stages, (str, dict)) or not isinstance(self.stages, (list, tuple)) \
                or not all(isinstance(s, Stage) for s in self.stages):
            _fail("stages", self.stages, "must be a list of Stage ([[stages]] tables in TOML)")
        object.__setattr__(self, "stages", tuple(self.stages))
        names = [s.name for s in self.stages]
        for n in names:
            if names.count(n) > 1:
                _fail("stages[].name", n, "names two stages", "give each stage its own name")
        _check_cross(self)

    @property
    def opens_orifice(self) -> bool:
        """Whether a stage opens a gap in the floor (the engine then compiles its corners in,
        docs/MODEL.md 3.5)."""
        return any((len(s.orifice) == 2 and s.orifice[1] > s.orifice[0])
                   or s.orifice_diameters > 0 for s in self.stages)

    @property
    def max_steps(self) -> int:
        """Steps of the whole run at most: the stages' budgets summed, or run.steps."""
        return sum(s.steps for s in self.stages) if self.stages else self.run.steps

    def replace(self, **groups: dict[str, Any]) -> SceneConfig:
        """A copy with some keys changed: ``cfg.replace(run={"steps": 10})``."""
        return from_dict(_merge(to_dict(self), groups), name=self.name)


_GROUPS = {"material": Material, "packing": Packing, "run": Run, "numerics": Numerics,
           "model": Model, "output": Output}
_ARRAYS = {"walls": WallSpec}  # arrays of tables ([[walls]])


def _check_cross(cfg: SceneConfig) -> None:
    """Checks that need two groups. The contact stability limit needs the disks' masses and is
    checked where they are known (``Simulation``; ``deposition.preflight``)."""
    dt = cfg.run.dt
    for key in ("gamma_t", "gamma_r"):
        rate = getattr(cfg.material, key)
        if rate * dt >= 1.0:
            _fail(f"material.{key}", rate,
                  f"{key} * run.dt = {rate * dt:.3g} must be < 1 (a global damping faster than "
                  f"one time step reverses the velocities)", f"lower {key} or run.dt")
    _check_parts(cfg)
    named = [w.wall for w in cfg.walls]
    for w in set(named):
        if named.count(w) > 1:
            _fail("walls", w, "names this wall twice (one [[walls]] entry per wall)")
    for w in cfg.walls:
        if w.motion == "fixed" and w.wall != "top":
            _fail("walls.motion", w.motion, f"wall {w.wall!r} is fixed already (only the lid, "
                  'wall = "top", needs an entry to stand still)')
        if cfg.packing.box_height and w.wall == "top" and w.position >= cfg.packing.box_height:
            _fail("walls.position", w.position, f"must be below packing.box_height = "
                  f"{cfg.packing.box_height} m (the lid stands in the gridded domain)")
        if cfg.packing.periodic_x and w.wall in ("left", "right"):
            _fail("walls.wall", w.wall, "does not exist in a periodic box (packing.periodic_x)")
    if cfg.packing.dim == 3:
        _check_3d(cfg)
    p, slots = cfg.packing, cfg.numerics.contact_slots
    if not p.particle_file:
        n = p.n_seeded
        # The pair table (2, n, slots) is indexed with Taichi's i32.
        if 2 * n * slots > I32_MAX:
            _fail("packing.n_columns * packing.n_rows" + (" * packing.n_depth"
                                                          if p.dim == 3 else ""), n,
                  f"with numerics.contact_slots = {slots} the contact table needs "
                  f"2 * n * slots = {2 * n * slots} entries, more than {I32_MAX} (Taichi's i32 "
                  f"index)", "fewer disks or fewer contact_slots")
        _check_slots(p, cfg.numerics)


def _check_parts(cfg: SceneConfig) -> None:
    """The contact parts against the scene: each has kernels for its dimension, and one that
    acts on the spins has them integrated (their declarations: ``dims``,
    ``needs_rotation``)."""
    dim = cfg.packing.dim
    for part, _ in PARTS.chosen(cfg.material):
        key = (f"material.{part.family}" + ("" if part.family in LAW_FAMILIES else ".model"))
        off = (f"leave [material.{part.family}] out" if part.family not in LAW_FAMILIES else
               f'set {part.family} = "none"' if part.family in OPTIONAL else
               f"choose another {part.family} part")
        if dim not in part.dims:
            why = ("twisting turns a contact about its normal, which a disk cannot (its spin is "
                   "along z, normal to every contact)" if part.family == "twisting" else
                   f"this part has kernels for {'spheres' if dim == 2 else 'disks'} only")
            _fail(key, part.name, f"{why} (its dimensions: {', '.join(map(str, part.dims))})",
                  f"{off}, or packing.dim = {part.dims[0]}")
        if part.needs_rotation and not cfg.model.rotation:
            _fail(key, part.name, f"needs model.rotation = true (the {part.family} torque acts "
                  "on the spins)", f"{off} or rotation = true")


def _check_3d(cfg: SceneConfig) -> None:
    """What a 3D scene (packing.dim = 3) cannot have yet, or must have."""
    m = cfg.material
    if m.mass_model != "sphere":
        _fail("material.mass_model", m.mass_model, "a 3D scene's bodies are spheres",
              'set mass_model = "sphere"')
    for w in cfg.walls:
        if w.motion == "velocity" or (w.motion == "servo" and w.wall != "top"):
            _fail("walls.motion", w.motion, "in a 3D scene only the lid moves, as a servo (a "
                  "wall at a prescribed velocity, or a servoed side or floor, is 2D only for "
                  "now)", 'give wall = "top" with motion = "servo" or "fixed", or leave the '
                  "entry out")
    if cfg.opens_orifice:
        _fail("stages.orifice", "open", "an orifice is 2D only for now",
              "leave the stages' orifice out of a 3D scene")


def _check_slots(p: Packing, numerics: Numerics) -> None:
    """A seeded packing whose sizes allow more neighbours within the skin than the default
    contact table has slots could stop mid-run: refuse it now, naming the number
    (docs/MODEL.md 1.7). A ``contact_slots`` set below the bound on purpose (a smaller table
    is faster, and the bound is 1.2 - 2 times what dense packings reach) is the user's
    choice: the run-time guard names the setting if a disk ever overflows it."""
    bound, slots = scene_bound(p, numerics), numerics.contact_slots
    if bound > slots and slots == Numerics.contact_slots:
        lo, hi = p.diameter_range
        most = 4096  # numerics.contact_slots' upper limit
        _fail("numerics.contact_slots", slots,
              f"packing.sizes = {p.sizes!r} with diameters {lo:.4g} to {hi:.4g} m (ratio "
              f"{hi / lo:.3g}) allows up to {bound if bound <= most else f'{bound:.3g}'} "
              f"neighbours within the skin of one disk, more than the table's {slots} slots",
              f"raise numerics.contact_slots to {bound}, or narrow the distribution"
              if bound <= most else f"narrow the distribution (at most {most} slots)")


def _merge(base: dict, update: dict) -> dict:
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
    for k, v in update.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k].update(v)
        else:
            out[k] = v
    return out


def _unknown(key: Any, known) -> ConfigError:
    if not isinstance(key, str):
        return ConfigError(f"key {key!r}: keys must be strings; known: {', '.join(sorted(known))}")
    hint = difflib.get_close_matches(key, list(known), n=1)
    return ConfigError(f"unknown key {key!r}" + (f" (did you mean {hint[0]!r}?)" if hint else "")
                       + f"; known: {', '.join(sorted(known))}")


def from_dict(doc: dict[str, Any], name: str = "custom") -> SceneConfig:
    """Build a validated config from nested dicts (TOML tables), rejecting unknown keys.

    A ``preset`` key at top level starts from that preset and overrides what follows.
    """
    if not isinstance(doc, dict):
        raise ConfigError(f"a scene must be a table of tables, not {type(doc).__name__}")
    doc = dict(doc)
    base = SceneConfig()
    if "preset" in doc:
        base = preset(doc.pop("preset"))
    name = doc.pop("name", name if name != "custom" else base.name)
    if not isinstance(name, str):
        raise ConfigError(f"name = {name!r}: must be a string")
    stages = _stages_of(doc.pop("stages")) if "stages" in doc else base.stages
    groups, arrays = {}, {}
    for key in [k for k in doc if k in _ARRAYS]:
        arrays[key] = _array_of_tables(key, doc.pop(key))
    for key, value in doc.items():
        if key not in _GROUPS:
            raise _unknown(key, list(_GROUPS) + list(_ARRAYS) + ["name", "preset", "stages"])
        if not isinstance(value, dict):
            raise ConfigError(f"{key} = {value!r}: must be a table ([{key}] in TOML)")
        cls = _GROUPS[key]
        known = {f.name for f in fields(cls)}
        for sub in value:
            if sub not in known:
                err = _unknown(sub, known)
                raise ConfigError(f"[{key}] {err}")
        groups[key] = value
    kwargs = {}
    for key, cls in _GROUPS.items():
        values = dataclasses.asdict(getattr(base, key))
        values.update(groups.get(key, {}))
        floats = {f.name for f in fields(cls) if isinstance(f.default, float)}
        values = {k: (_as_float(f"{key}.{k}", v) if k in floats else v)
                  for k, v in values.items()}
        kwargs[key] = cls(**values)
    for key in _ARRAYS:
        kwargs[key] = arrays.get(key, getattr(base, key))
    return SceneConfig(name=name, stages=stages, **kwargs)


_STAGE_KEYS = {f.name for f in fields(Stage)}
_STAGE_FLOATS = ("settle_ke", "orifice_diameters", "stop_fraction_out")


def _stages_of(value: Any) -> tuple[Stage, ...]:
    """The ``[[stages]]`` array of tables as Stages: each table's keys known, name and steps
    given, integers for floats accepted."""
    if isinstance(value, (str, dict)) or not isinstance(value, (list, tuple)):
        raise ConfigError(f"stages = {_show(value)}: must be an array of tables "
                          "([[stages]] in TOML)")
    out = []
    for i, table in enumerate(value, start=1):
        where = f"stages[{i}]"
        if isinstance(table, Stage):  # cfg.replace(stages=[Stage(...)])
            out.append(table)
            continue
        if not isinstance(table, dict):
            raise ConfigError(f"{where} = {_show(table)}: must be a table ([[stages]] in TOML)")
        for sub in table:
            if sub not in _STAGE_KEYS:
                raise ConfigError(f"[[stages]] {i}: {_unknown(sub, _STAGE_KEYS)}")
        for required in ("name", "steps"):
            if required not in table:
                raise ConfigError(f"{where}: {required} is required (e.g. name = \"fill\", "
                                  "steps = 200000)")
        values = {k: (_as_float(f"{where}.{k}", v) if k in _STAGE_FLOATS else v)
                  for k, v in table.items()}
        if isinstance(values.get("orifice"), (list, tuple)):
            values["orifice"] = [_as_float(f"{where}.orifice", x) for x in values["orifice"]]
        out.append(Stage(**values))
    return tuple(out)


def _array_of_tables(key: str, value: Any) -> tuple:
    """The entries of ``[[key]]`` (a list of tables) as validated dataclasses."""
    cls = _ARRAYS[key]
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, dict) for v in value):
        raise ConfigError(f"{key} = {_show(value)}: must be an array of tables ([[{key}]] "
                          "in TOML, one per entry)")
    known = {f.name for f in fields(cls)}
    floats = {f.name for f in fields(cls) if isinstance(f.default, float)}
    out = []
    for k, entry in enumerate(value):
        for sub in entry:
            if sub not in known:
                raise ConfigError(f"[[{key}]] entry {k + 1}: {_unknown(sub, known)}")
        out.append(cls(**{s: (_as_float(f"{key}.{s}", v) if s in floats else v)
                          for s, v in entry.items()}))
    return tuple(out)


def to_dict(cfg: SceneConfig) -> dict[str, Any]:
    return {"name": cfg.name, **{k: dataclasses.asdict(getattr(cfg, k)) for k in _GROUPS},
            "stages": [dataclasses.asdict(s) for s in cfg.stages],
            **{k: [dataclasses.asdict(x) for x in getattr(cfg, k)] for k in _ARRAYS}}


def to_toml(cfg: SceneConfig) -> str:
    """TOML text that :func:`load_toml` reads back to an equal config."""
    lines = [f"name = {_toml_value(cfg.name)}"]
    for key in _GROUPS:
        lines.append(f"\n[{key}]")
        for k, v in dataclasses.asdict(getattr(cfg, key)).items():
            lines.append(f"{k} = {_toml_value(v)}")
    for stage in cfg.stages:  # none: the text is what it was before stages existed
        lines.append("\n[[stages]]")
        for k, v in dataclasses.asdict(stage).items():
            lines.append(f"{k} = {_toml_value(v)}")
    for key in _ARRAYS:
        for item in getattr(cfg, key):
            lines.append(f"\n[[{key}]]")
            for k, v in dataclasses.asdict(item).items():
                lines.append(f"{k} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"


_TOML_ESCAPES = {"\\": "\\\\", '"': '\\"'}


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):  # a TOML basic string: escape \\, " and control characters
        return '"' + "".join(_TOML_ESCAPES.get(c, c) if c >= " " and c != "\x7f"
                             else f"\\u{ord(c):04x}" for c in v) + '"'
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):  # a part's table ([material.cohesion]), inline: its keys are names
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return str(v)


def loads_toml(text: str, name: str = "custom", base_dir: Path | None = None,
               source: str | None = None) -> SceneConfig:
    """A scene from TOML text; ``source`` (the file's path) names it in every error, and an
    empty file is refused: it would silently run the defaults, the paper's whole scene."""
    where = f"scene file {source!r}: " if source else ""
    if not isinstance(text, str):
        raise ConfigError(f"a scene must be TOML text, not {type(text).__name__}")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}not valid TOML: {exc}") from None
    except RecursionError:  # tomllib recurses into nested arrays and inline tables
        raise ConfigError(f"{where}not valid TOML for a scene: arrays or tables nested too "
                          "deeply") from None
    if source and not doc:
        raise ConfigError(f"{where}sets nothing (empty, or comments only): to run a preset, "
                          f"name it (--scene NAME, NAME one of {', '.join(PRESETS)}), or "
                          "begin the "
                          'file with preset = "paper" and change what differs')
    try:
        cfg = from_dict(doc, name=name)
    except ConfigError as exc:
        raise ConfigError(f"{where}{exc}") from None
    pf = cfg.packing.particle_file
    if pf and base_dir is not None and not Path(pf).is_absolute():
        cfg = cfg.replace(packing={"particle_file": str((base_dir / pf).resolve())})
    return cfg


def load_toml(path: str | Path) -> SceneConfig:
    """Read a scene file; a relative ``particle_file`` is taken relative to the TOML file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read scene file {str(path)!r}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"scene file {str(path)!r} is not UTF-8 text") from None
    return loads_toml(text, name=path.stem, base_dir=path.parent, source=str(path))


def preset(name: str) -> SceneConfig:
    """``paper``: docs/MODEL.md, section 1.6. ``small``: 400 disks, same physics, a few seconds.
    ``frictionless``: the paper without friction. ``column``: a tall narrow silo (Janssen).
    ``spheres``: 10,164 spheres in 3D (22 x 22 on the floor, 21 layers); ``spheres-small``:
    1,728 (12 x 12 x 12)."""
    if name == "paper":
        return SceneConfig(name="paper")
    if name == "small":
        return SceneConfig(
            name="small",
            packing=Packing(n_columns=20, n_rows=20),
            run=Run(steps=120_000, frames=40),
        )
    if name == "frictionless":
        # The paper's pile without friction: no tangential history, no spins compiled in.
        return SceneConfig(
            name="frictionless",
            material=Material(mu=0.0, mu_wall=0.0),
            model=Model(rotation=False, friction=False, tangential_damping=False,
                        wall_friction=False),
        )
    if name == "column":
        # Janssen's silo (docs/ANALYSIS.md, section 5): the paper's disks and contact law in a
        # box 18 pitches = 19.8 large diameters wide, 190 rows that settle to a pile about 150
        # mean diameters high (H / W ~ 7: the side walls carry most of the weight). It stops
        # once at rest (trimmed kinetic energy per disk below 1e-14 J) or after 1.2e6 steps.
        return SceneConfig(
            name="column",
            packing=Packing(n_columns=18, n_rows=190),
            run=Run(steps=1_200_000, frames=0, settle_ke=1e-14),
        )
    if name in ("spheres", "spheres-small"):
        # A 3D pile of the paper's bidisperse grains (16 and 18 mm, a quarter large) poured
        # from a lattice into a box with four side walls, under the small preset's law and
        # friction, z up (docs/MODEL.md, section 9); 26 contact slots, the 3D packing bound
        # of these sizes. It stops once at rest (1e-11 J per sphere, trimmed: at 1e-8 the
        # walls still carried 0.2 % less than the weight).
        side, layers = (22, 21) if name == "spheres" else (12, 12)
        return SceneConfig(
            name=name,
            packing=Packing(dim=3, n_columns=side, n_depth=side, n_rows=layers),
            run=Run(steps=400_000 if name == "spheres" else 200_000, frames=40,
                    settle_ke=1e-11),
            numerics=Numerics(contact_slots=26),
        )
    hint = difflib.get_close_matches(str(name), PRESETS, n=1)
    raise ConfigError(f"preset = {name!r}: unknown; choose {', '.join(PRESETS)}, or give a "
                      f".toml file" + (f" (did you mean {hint[0]!r}?)" if hint else ""))


PRESETS = ("paper", "small", "frictionless", "column", "spheres", "spheres-small")


def load_scene(spec: str) -> SceneConfig:
    """A preset name or a path to a TOML file."""
    if spec in PRESETS:
        return preset(spec)
    if spec.endswith(".toml") or Path(spec).exists():
        return load_toml(spec)
    hint = difflib.get_close_matches(spec, PRESETS, n=1)
    raise ConfigError(f"--scene {spec!r}: not a preset ({', '.join(PRESETS)}) nor a .toml file"
                      + (f" (did you mean {hint[0]!r}?)" if hint else ""))
