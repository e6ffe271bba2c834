"""Checks of scene values: each failure a ConfigError naming the key, the value, the
accepted range and, where one is near, the value meant ("did you mean")."""

from __future__ import annotations

import difflib
import math
from typing import Any

from ..core.errors import ConfigError


def _show(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 4] + " ..."


def _fail(key: str, value: Any, expected: str, fix: str = "") -> None:
    msg = f"{key} = {_show(value)}: {expected}"
    if fix:
        msg += f" ({fix})"
    raise ConfigError(msg)


# Integers handed to kernels (counts, capacities, steps per launch) are Taichi i32; the others
# (steps, seed, frames) are stored as int64 in checkpoints.
I32_MAX = 2**31 - 1
I64_MAX = 2**63 - 1


def _check_number(key: str, value: Any, *, integer: bool = False, max_int: int = I64_MAX
                  ) -> None:
    kinds = (int,) if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, kinds):
        _fail(key, value, f"must be {'an integer' if integer else 'a number'}, "
                          f"not {type(value).__name__}")
    if integer and value > max_int:
        _fail(key, value, f"must be <= {max_int}")
    if integer and value < -I64_MAX:
        _fail(key, value, f"must be >= {-I64_MAX}")
    if not integer and not math.isfinite(value):
        _fail(key, value, "must be finite")


def _check_text(key: str, value: Any, what: str) -> None:
    """A string that TOML (hence checkpoints and snapshots) can hold: no lone surrogates."""
    if not isinstance(value, str):
        _fail(key, value, f"must be {what}")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        _fail(key, value, f"must be {what} of valid Unicode (it holds a lone surrogate)")


def _check_name(key: str, value: Any) -> None:
    """A name that becomes a folder or file name (``out/<name>``, ``dem_<name>``): one plain
    path component, so that no output is ever written outside the folder it belongs in."""
    _check_text(key, value, "a string")
    if not value.strip():
        _fail(key, value, "must not be empty", 'name the scene, e.g. name = "pile"')
    if any(c in value for c in "/\\\0") or value in (".", ".."):
        _fail(key, value, "is a path, not a name: outputs named by it would be written "
                          "outside their folder", "use letters, digits, '-', '_' and '.'")


def _positive(key: str, value: Any, unit: str = "", integer: bool = False,
              max_int: int = I64_MAX) -> None:
    _check_number(key, value, integer=integer, max_int=max_int)
    if value <= 0:
        _fail(key, value, f"must be > 0{' ' + unit if unit else ''}")


def _in_range(key, value, lo, hi, *, lo_open=False, hi_open=False, unit=""):
    _check_number(key, value)
    too_low = value <= lo if lo_open else value < lo
    too_high = value >= hi if hi_open else value > hi
    if too_low or too_high:
        interval = f"{'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
        _fail(key, value, f"must lie in {interval}{' ' + unit if unit else ''}")


def _choice(key: str, value: Any, choices: tuple[str, ...]) -> None:
    if not isinstance(value, str) or value not in choices:
        hint = (difflib.get_close_matches(str(value), choices, n=1)
                or [c for c in choices if str(value) and c.startswith(str(value))][:1])
        _fail(key, value, f"must be one of {', '.join(choices)}",
              f"did you mean {hint[0]!r}?" if hint else "")


def _as_float(key: str, v: Any) -> Any:
    """An integer given for a float key (TOML ``k_n = 20000000``) becomes a float."""
    if isinstance(v, int) and not isinstance(v, bool):
        try:
            return float(v)
        except OverflowError:
            _fail(key, v, "must be finite (too large for a float)")
    return v


