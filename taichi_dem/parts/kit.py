"""What a contact part is: its declarations, and the checks of a scene's choice of one.

A part is one sub-model of the contact law, of one *family*, as LAMMPS's ``pair granular``
composes its normal, damping, tangential, rolling and twisting sub-models. It declares, as
data the rest of the code derives from:

- ``params``: its parameters (:class:`Param`: unit, range, whether required);
- ``history``: its per-contact history (:class:`History`), carried across rebuilds,
  renumbering and checkpoints by the engine;
- its share of the stiffness that the stable time step and the guards see: ``linearise``
  (the normal and tangential parts: the linear law's keys they stand for at a reference
  contact), ``dashpot_factor`` (a damping part), ``stiffness`` (a cohesion part's extra
  N/m), or none, with the reason (``no_stiffness_because``);
- ``lammps``: how it is written to a LAMMPS deck, or why it cannot be (``lammps_refusal``);
- ``kernels``: a function that returns its Taichi side, called by the engine after
  ``ti.init`` (so that reading a scene never imports Taichi); a damping part has none (it
  is a factor of the normal part's dashpot);
- ``dims``, ``needs`` and ``needs_rotation``: where it applies.

Two ways to choose. The *law families* (:data:`LAW_FAMILIES`) are chosen by name,
``material.normal = "hertz"``, and their parameters are the material's own keys
(``material.youngs_modulus``), as LIGGGHTS's sub-models read its material properties:
several parts share one (``restitution``). ``material.law`` names a preset of the normal,
damping and tangential parts (:data:`LAW_PRESETS`). The *table families*
(:data:`TABLE_FAMILIES`) are a table each, ``[material.cohesion]`` with ``model`` and the
part's parameters, checked here with "did you mean".

No Taichi here, and nothing of the package above :mod:`taichi_dem.core`.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from ..core.errors import ConfigError

# The families, in the order the law applies them (docs/ARCHITECTURE.md, "Contact parts").
# A law family is chosen by material.<family> = "<part>"; the normal, damping and tangential
# families always have a part, rolling and twisting may be "none". A table family is a
# table [material.<family>] whose ``model`` names the part ("none": no part of it).
LAW_FAMILIES = ("normal", "damping", "tangential", "rolling", "twisting")
TABLE_FAMILIES = ("cohesion",)
FAMILIES = LAW_FAMILIES + TABLE_FAMILIES
OPTIONAL = ("rolling", "twisting") + TABLE_FAMILIES
NONE = "none"
MODEL_KEY = "model"
# material.law: a preset of the normal, damping and tangential parts.
LAW_PRESETS = {
    "linear": {"normal": "linear", "damping": "viscoelastic", "tangential": "linear_history"},
    "hertz_mindlin": {"normal": "hertz", "damping": "tsuji", "tangential": "mindlin"},
}


@dataclass(frozen=True)
class Param:
    """One parameter of a part: ``name`` (its key in the table, or of ``[material]`` for a
    law family), ``unit`` (SI, 2D), ``doc`` (what it is, for errors and docs), the accepted
    range [``lo``, ``hi``] (``lo_open``, ``hi_open``: the end itself refused), and
    ``default`` (None: the scene must give it; a law family's key then defaults to 0, "not
    given")."""

    name: str
    unit: str
    doc: str
    lo: float = 0.0
    hi: float = math.inf
    lo_open: bool = True
    default: float | None = None
    hi_open: bool = False

    def check(self, key: str, value: Any) -> float:
        """``value`` as a float, or a ConfigError naming ``key``, the value and the range."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key} = {value!r}: must be a number ({self.doc}, {self.unit})")
        value = float(value)
        if not math.isfinite(value) or not self.admits(value):
            interval = (f"{'(' if self.lo_open else '['}{self.lo:g}, "
                        + ("inf)" if self.hi == math.inf else
                           f"{self.hi:g}{')' if self.hi_open else ']'}"))
            raise ConfigError(f"{key} = {value!r}: must lie in {interval} {self.unit} "
                              f"({self.doc})")
        return value

    def admits(self, value: float) -> bool:
        """Whether ``value`` lies in the range."""
        low = value <= self.lo if self.lo_open else value < self.lo
        high = value >= self.hi if self.hi_open else value > self.hi
        return not (low or high)


@dataclass(frozen=True)
class History:
    """One per-contact history value of a part: ``name`` (the contact table's field), its
    ``width`` (1: a scalar; 2 or 3: a vector of the scene's dimension) and ``signed`` (seen
    from the other body it is minus the value seen from this one, as a spring's stretch
    is)."""

    name: str
    width: int
    signed: bool


@dataclass(frozen=True)
class Reference:
    """The contact the stable time step linearises a nonlinear law at: the contact radii
    a = sqrt(R* delta) of the lightest bodies with each other (``a_pair``) and with a wall
    (``a_wall``) at the largest overlap the scene is expected to reach, m; and the damping
    part's ``damping_factor`` (b = factor sqrt(S m*)), which a part that damps with it reads."""

    a_pair: float
    a_wall: float
    damping_factor: float


@dataclass(frozen=True)
class Part:
    """A contact part (module docstring). ``doc``: its section of docs/MODEL.md.

    Its share of the stiffness the stable time step and the guards see, by family:

    - normal, tangential: ``linearise(material, reference) -> {key: value}``, the linear
      law's keys (k_n, k_wall; k_t, zeta_t) it stands for at a :class:`Reference` contact
      ({} for a linear part), and for a normal part ``constant_stiffness`` (its k does not
      depend on the overlap: the stable step needs no reference contact);
    - damping: ``dashpot_factor(material) -> c``, the dashpot b = c sqrt(S m*) of a contact
      of stiffness S = d f_n / d delta, and ``linearise`` (its zeta_n);
    - cohesion: ``stiffness(values) -> N/m``, added to k_n and k_wall;
    - or none: ``no_stiffness_because`` says why.

    ``lammps``: None (``lammps_refusal`` says why) or a function ``(values) -> str``, its
    words in a ``pair granular`` line. ``dims``: the dimensions it has kernels for (2:
    disks, 3: spheres); ``kernels(dim)`` makes them for one (None: a damping part, whose
    factor the normal part's dashpot multiplies). ``history``: its histories, or a function
    of the dimension that gives them. ``needs``: ``(family, (part, ...), why)`` for each
    other family it works with only some parts of. ``needs_rotation``: it acts on the
    spins (the scene must integrate them)."""

    family: str
    name: str
    doc: str
    params: tuple[Param, ...]
    kernels: Callable[[int], Any] | None
    history: tuple[History, ...] | Callable[[int], tuple[History, ...]] = ()
    stiffness: Callable[[Mapping[str, float]], float] | None = None
    no_stiffness_because: str = ""
    lammps: Callable[[Mapping[str, float]], str] | None = None
    lammps_refusal: str = ""
    dims: tuple[int, ...] = (2,)
    linearise: Callable[[Any, Reference], dict] | None = None
    constant_stiffness: bool = False
    dashpot_factor: Callable[[Any], float] | None = None
    needs: tuple[tuple[str, tuple[str, ...], str], ...] = ()
    needs_rotation: bool = False

    def __post_init__(self):
        if self.family not in FAMILIES:
            raise ValueError(f"part {self.name!r}: family {self.family!r} is none of "
                             f"{', '.join(FAMILIES)}")
        declared = {"normal": self.linearise, "tangential": self.linearise,
                    "damping": self.dashpot_factor}.get(self.family, self.stiffness)
        if declared is None and not self.no_stiffness_because:
            raise ValueError(f"part {self.name!r}: declare its stiffness, or why it has none")
        if self.family == "damping" and self.linearise is None:
            raise ValueError(f"part {self.name!r}: a damping part declares the zeta_n it "
                             "stands for (linearise)")
        if self.kernels is None and self.family != "damping":
            raise ValueError(f"part {self.name!r}: only a damping part has no kernels")
        if self.lammps is None and not self.lammps_refusal:
            raise ValueError(f"part {self.name!r}: declare its LAMMPS words, or why there "
                             "are none")

    def member(self, param: str) -> str:
        """The name of a parameter in the kernels' parameter struct: ``<family>_<param>``
        (a table family's; a law family's are the struct's own members)."""
        return f"{self.family}_{param}"

    def histories(self, dim: int) -> tuple[History, ...]:
        """Its per-contact histories in a ``dim``-dimensional scene."""
        return tuple(self.history(dim) if callable(self.history) else self.history)

    def extra_stiffness(self, values: Mapping[str, float]) -> float:
        """N/m this part adds to the normal stiffness at these parameter values (0: none)."""
        return 0.0 if self.stiffness is None else float(self.stiffness(values))


class Table(dict):
    """A scene's checked table of one family (``{"model": name, <param>: value}``): a dict
    that cannot change and hashes by its items, as the frozen config that holds it does."""

    def __hash__(self):
        return hash(tuple(sorted(self.items())))

    def _frozen(self, *args, **kwargs):
        raise TypeError("a part's table cannot change: use cfg.replace(material={...})")

    __setitem__ = __delitem__ = update = pop = popitem = clear = setdefault = _frozen

    def __reduce__(self):  # copies and pickles (the study's worker processes) rebuild it whole
        return (Table, (dict(self),))


class Registry:
    """The parts, by family and name. :meth:`choose` checks a scene's table."""

    def __init__(self, parts=()):
        self._parts: dict[str, dict[str, Part]] = {f: {} for f in FAMILIES}
        for part in parts:
            self.add(part)

    def add(self, part: Part) -> Part:
        if not isinstance(part, Part):
            raise TypeError(f"{part!r} is not a Part")
        if part.name == NONE or part.name in self._parts[part.family]:
            raise ValueError(f"a {part.family} part named {part.name!r} exists already")
        self._parts[part.family][part.name] = part
        return part

    def remove(self, part: Part) -> None:
        del self._parts[part.family][part.name]

    def names(self, family: str) -> tuple[str, ...]:
        """The names a scene may choose in ``family``: ``none`` first where it is
        optional."""
        return ((NONE,) if family in OPTIONAL else ()) + tuple(self._parts[family])

    def get(self, family: str, name: str) -> Part | None:
        """The part, or None for ``none``."""
        return None if name == NONE else self._parts[family][name]

    def choose(self, family: str, table: Any) -> Table:
        """A scene's ``[material.<family>]`` table (or just its model's name) checked and
        normalised: a :class:`Table` ``{"model": name, <param>: float, ...}``, every parameter
        present (the defaults filled in). ConfigError names the key, the value and the fix."""
        where = f"material.{family}"
        if isinstance(table, str):
            table = {MODEL_KEY: table}
        if not isinstance(table, Mapping):
            raise ConfigError(f"{where} = {table!r}: must be a table ([{where}] in TOML, "
                              f'with model = "{self.names(family)[-1]}") or a model\'s name')
        table = dict(table)
        name = table.pop(MODEL_KEY, NONE)
        names = self.names(family)
        if not isinstance(name, str) or name not in names:
            hint = difflib.get_close_matches(str(name), names, n=1)
            raise ConfigError(f"{where}.model = {name!r}: unknown; choose "
                              f"{', '.join(names)}"
                              + (f" (did you mean {hint[0]!r}?)" if hint else ""))
        part = self.get(family, name)
        known = [p.name for p in part.params] if part else []
        for key in table:
            if key not in known:
                hint = difflib.get_close_matches(str(key), known, n=1)
                raise ConfigError(
                    f"{where}: unknown key {key!r} for model = {name!r}"
                    + (f" (did you mean {hint[0]!r}?)" if hint else "")
                    + (f"; known: {', '.join(known)}" if known else
                       "; model = \"none\" takes no parameters"))
        out: dict[str, Any] = {MODEL_KEY: name}
        for p in part.params if part else ():
            if p.name not in table:
                if p.default is None:
                    raise ConfigError(f"{where}: model = {name!r} needs {p.name} ({p.doc}, "
                                      f"{p.unit}); add {p.name} = <value> to [{where}]")
                out[p.name] = float(p.default)
            else:
                out[p.name] = p.check(f"{where}.{p.name}", table[p.name])
        return Table(out)

    def chosen(self, material, families=FAMILIES) -> list[tuple[Part, dict[str, Any]]]:
        """The parts a material chose (not ``none``) of ``families``, each with its parameter
        values (a law family's: the material's keys it reads)."""
        out = []
        for family in families:
            if family in LAW_FAMILIES:
                part = self.get(family, material.model_of(family))
                values = ({p.name: getattr(material, p.name) for p in part.params}
                          if part else {})
            else:
                values = getattr(material, family)
                part = self.get(family, values[MODEL_KEY])
            if part is not None:
                out.append((part, values))
        return out

    def readers(self, key: str) -> list[Part]:
        """The law parts that read the material key ``key``."""
        return [part for family in LAW_FAMILIES for part in self._parts[family].values()
                if any(p.name == key for p in part.params)]

    def check_name(self, family: str, name: Any) -> None:
        """ConfigError for a name that is no part of ``family`` (with "did you mean")."""
        names = self.names(family)
        if not isinstance(name, str) or name not in names:
            hint = difflib.get_close_matches(str(name), names, n=1)
            raise ConfigError(f"material.{family} = {name!r}: must be one of "
                              f"{', '.join(names)}"
                              + (f" (did you mean {hint[0]!r}?)" if hint else ""))
