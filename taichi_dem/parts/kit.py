"""What a contact part is: its declarations, and the checks of a scene's choice of one.

A part is one sub-model of the contact law, of one *family* (as LAMMPS's ``pair granular``
composes normal, damping, tangential, rolling and twisting sub-models). It declares, as data
the rest of the code derives from:

- ``params``: its parameters (:class:`Param`: unit, range, whether required), read from the
  scene's table ``[material.<family>]`` and checked here, with "did you mean";
- ``history``: its per-contact history (:class:`History`), carried across rebuilds,
  renumbering and checkpoints by the engine;
- ``stiffness``: its share of the contact stiffness that the stable time step and the guards
  see (:meth:`Part.extra_stiffness`), or none, with the reason;
- ``lammps``: how it is written to a LAMMPS deck, or why it cannot be (``lammps_refusal``);
- ``kernels``: a function that returns its Taichi side, called by the engine after
  ``ti.init`` (so that reading a scene never imports Taichi).

No Taichi here, and nothing of the package above :mod:`taichi_dem.core`.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from ..core.errors import ConfigError

# The families a scene can choose a part of, each a table [material.<family>] whose ``model``
# names the part ("none": no part of that family). The normal, damping, tangential and
# rolling laws are still chosen by material.law and material.rolling (docs/ARCHITECTURE.md,
# "Contact parts").
FAMILIES = ("cohesion",)
NONE = "none"
MODEL_KEY = "model"


@dataclass(frozen=True)
class Param:
    """One parameter of a part: ``name`` (its key in the table), ``unit`` (SI, 2D), ``doc``
    (what it is, for errors and docs), the accepted range [``lo``, ``hi``] (``lo_open``:
    ``lo`` itself refused), and ``default`` (None: the scene must give it)."""

    name: str
    unit: str
    doc: str
    lo: float = 0.0
    hi: float = math.inf
    lo_open: bool = True
    default: float | None = None

    def check(self, key: str, value: Any) -> float:
        """``value`` as a float, or a ConfigError naming ``key``, the value and the range."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key} = {value!r}: must be a number ({self.doc}, {self.unit})")
        value = float(value)
        low = value <= self.lo if self.lo_open else value < self.lo
        if not math.isfinite(value) or low or value > self.hi:
            interval = (f"{'(' if self.lo_open else '['}{self.lo:g}, "
                        + ("inf)" if self.hi == math.inf else f"{self.hi:g}]"))
            raise ConfigError(f"{key} = {value!r}: must lie in {interval} {self.unit} "
                              f"({self.doc})")
        return value


@dataclass(frozen=True)
class History:
    """One per-contact history value of a part: ``name`` (the contact table's field), its
    ``width`` (1: a scalar; 2: a vector in the plane) and ``signed`` (seen from the other
    body it is minus the value seen from this one, as a spring's stretch is)."""

    name: str
    width: int
    signed: bool


@dataclass(frozen=True)
class Part:
    """A contact part (module docstring). ``doc``: its section of docs/MODEL.md.
    ``stiffness``: None (it adds no stiffness: ``no_stiffness_because`` says why) or a
    function ``(values) -> N/m`` of its parameter values, added to k_n and k_wall where the
    stable time step and the guards read them. ``lammps``: None (``lammps_refusal`` says
    why) or a function ``(values) -> str``, its words in a ``pair granular`` line.
    ``dims``: the dimensions it has kernels for (2: disks, 3: spheres); ``kernels(dim)``
    makes them for one."""

    family: str
    name: str
    doc: str
    params: tuple[Param, ...]
    kernels: Callable[[int], Any]
    history: tuple[History, ...] = ()
    stiffness: Callable[[Mapping[str, float]], float] | None = None
    no_stiffness_because: str = ""
    lammps: Callable[[Mapping[str, float]], str] | None = None
    lammps_refusal: str = ""
    dims: tuple[int, ...] = (2,)

    def __post_init__(self):
        if self.family not in FAMILIES:
            raise ValueError(f"part {self.name!r}: family {self.family!r} is none of "
                             f"{', '.join(FAMILIES)}")
        if self.stiffness is None and not self.no_stiffness_because:
            raise ValueError(f"part {self.name!r}: declare its stiffness, or why it has none")
        if self.lammps is None and not self.lammps_refusal:
            raise ValueError(f"part {self.name!r}: declare its LAMMPS words, or why there "
                             "are none")

    def member(self, param: str) -> str:
        """The name of a parameter in the kernels' parameter struct: ``<family>_<param>``."""
        return f"{self.family}_{param}"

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
        return (NONE, *self._parts[family])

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

    def chosen(self, material) -> list[tuple[Part, dict[str, Any]]]:
        """The parts a material chose (not ``none``), each with its parameter values."""
        out = []
        for family in FAMILIES:
            table = getattr(material, family)
            part = self.get(family, table[MODEL_KEY])
            if part is not None:
                out.append((part, table))
        return out
