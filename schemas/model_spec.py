"""The model-version file format (docs/design.md, adding an effect).

```toml
name = "base+damping"
parent = "3f2a9c1e"             # optional: the parent's version id
dx_m = 0.25                     # optional
plugins = ["my_effects.py"]     # optional: user modules, relative to this file
[base]
EI_Nm2 = { value = 1.3068e11, fit = false }
[effects.bridge_damping]
zeta = { value = 0.02, fit = true, bounds = [0.0, 0.3] }
[effects.axle_loads]
```

This module checks the file's shape (keys, types); whether an effect or a parameter exists, and
whether a value lies in its bounds, is checked against the effect registry when the model is
built (:mod:`pipeline.physics.model_file`).
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


class ModelFileError(ValueError):
    """A model file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class ParamEntry:
    """A parameter as the file states it; ``None`` where the file leaves it to the default."""

    value: float | None = None
    fit: bool | None = None
    bounds: tuple[float, float] | None = None


@dataclass(frozen=True)
class ModelSpec:
    """A parsed model-version file, effects in file order."""

    name: str = ""
    parent: str | None = None
    dx_m: float | None = None
    plugins: tuple[str, ...] = ()
    base: Mapping[str, ParamEntry] = field(default_factory=dict)
    effects: tuple[tuple[str, Mapping[str, ParamEntry]], ...] = ()
    path: Path | None = None


TOP_KEYS = {
    "name": str,
    "parent": str,
    "dx_m": float,
    "plugins": list,
    "base": dict,
    "effects": dict,
}
ENTRY_KEYS = ("value", "fit", "bounds")


def suggest(key: str, allowed: list[str] | set[str]) -> str:
    """``"; did you mean 'x'?"`` for a near miss, with a hint when only the unit suffix differs."""
    allowed = sorted(allowed)
    stem = key.split("_")[0]
    same_stem = [a for a in allowed if a.split("_")[0] == stem and a != key]
    if same_stem:
        return (
            f"; did you mean {same_stem[0]!r}? (parameter names carry their SI unit: give the "
            f"value in {same_stem[0].split('_', 1)[1] if '_' in same_stem[0] else 'SI units'})"
        )
    close = difflib.get_close_matches(key, allowed, n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ModelFileError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _entry(value: Any, where: str) -> ParamEntry:
    if not isinstance(value, Mapping):
        return ParamEntry(value=_number(value, where))
    unknown = sorted(set(value) - set(ENTRY_KEYS))
    if unknown:
        hint = " (units are fixed by the parameter name)" if "unit" in unknown else ""
        raise ModelFileError(
            f"{where}: unknown key(s) {unknown}; allowed: {list(ENTRY_KEYS)}{hint}"
        )
    fit = value.get("fit")
    if fit is not None and not isinstance(fit, bool):
        raise ModelFileError(f"{where}.fit: expected true or false, got {fit!r}")
    bounds = value.get("bounds")
    if bounds is not None:
        if not isinstance(bounds, list) or len(bounds) != 2:
            raise ModelFileError(f"{where}.bounds: expected [low, high], got {bounds!r}")
        bounds = (
            _number(bounds[0], f"{where}.bounds[0]"),
            _number(bounds[1], f"{where}.bounds[1]"),
        )
        if bounds[0] > bounds[1]:
            raise ModelFileError(
                f"{where}.bounds: low must be <= high, got [{bounds[0]}, {bounds[1]}]"
            )
    v = value.get("value")
    return ParamEntry(None if v is None else _number(v, f"{where}.value"), fit, bounds)


def parse_model_spec(data: Mapping[str, Any], source: str = "<model>") -> ModelSpec:
    """Check the shape of a model file's parsed TOML and return its :class:`ModelSpec`."""
    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        raise ModelFileError(
            f"{source}: unknown key {unknown[0]!r}{suggest(unknown[0], set(TOP_KEYS))}; "
            f"allowed: {sorted(TOP_KEYS)}"
        )
    for key, kind in TOP_KEYS.items():
        if key in data and not isinstance(data[key], int | float if kind is float else kind):
            raise ModelFileError(
                f"{source}: {key}: expected {kind.__name__}, got {type(data[key]).__name__}"
            )
    dx = data.get("dx_m")
    if dx is not None:
        dx = _number(dx, f"{source}: dx_m")
        if dx <= 0:
            raise ModelFileError(f"{source}: dx_m: must be > 0 m, got {dx!r}")
    plugins = data.get("plugins", [])
    if not all(isinstance(p, str) for p in plugins):
        raise ModelFileError(f"{source}: plugins: expected a list of paths, got {plugins!r}")
    base = {k: _entry(v, f"{source}: base.{k}") for k, v in data.get("base", {}).items()}
    effects = []
    for name, table in data.get("effects", {}).items():
        if not isinstance(table, Mapping):
            raise ModelFileError(f"{source}: effects.{name}: expected a table, got {table!r}")
        effects.append(
            (name, {k: _entry(v, f"{source}: effects.{name}.{k}") for k, v in table.items()})
        )
    return ModelSpec(
        name=str(data.get("name", "")),
        parent=data.get("parent"),
        dx_m=dx,
        plugins=tuple(plugins),
        base=base,
        effects=tuple(effects),
    )


def read_model_spec(path: str | Path) -> ModelSpec:
    """Read and shape-check a model-version TOML file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelFileError(f"{path}: not valid TOML: {exc}") from None
    spec = parse_model_spec(data, str(path))
    return ModelSpec(spec.name, spec.parent, spec.dx_m, spec.plugins, spec.base, spec.effects, path)
