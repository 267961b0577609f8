"""Model versions: a model-version file resolved against the effect registry.

The version id is the first 8 hex digits of the SHA-256 of the canonical JSON of the parsed file
with every effect parameter's defaults filled in, effect order kept, and ``name`` and
``parent`` left out, so a renamed copy is the same model (docs/design.md, adding an effect).
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.physics.effects import Effect, EffectError, ParamSetting, get_effect
from pipeline.physics.model import BASE_FIT_DEFAULTS, BridgeCase, Model, base_params
from schemas.model_spec import ModelFileError, ModelSpec, ParamEntry, read_model_spec, suggest


def _no_negative_zero(obj: Any) -> Any:
    if isinstance(obj, float):
        return 0.0 if obj == 0 else obj
    if isinstance(obj, dict):
        return {k: _no_negative_zero(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_no_negative_zero(v) for v in obj]
    return obj


@dataclass(frozen=True)
class ModelVersion:
    """A validated model version: effects with every parameter setting filled in."""

    spec: ModelSpec
    effects: tuple[tuple[type[Effect], dict[str, ParamSetting]], ...]

    @property
    def name(self) -> str:
        """The version's name (not part of its id)."""
        return self.spec.name

    @property
    def parent(self) -> str | None:
        """The parent's version id, if recorded."""
        return self.spec.parent

    def canonical(self) -> dict[str, Any]:
        """The canonical content the version id is computed from."""

        def entry(e: ParamEntry | ParamSetting) -> dict[str, Any]:
            b = None if e.bounds is None else [float(e.bounds[0]), float(e.bounds[1])]
            return {"value": e.value, "fit": e.fit, "bounds": b}

        return {
            "dx_m": self.spec.dx_m,
            "plugins": list(self.spec.plugins),
            "base": {
                k: entry(
                    ParamEntry(
                        v.value, BASE_FIT_DEFAULTS.get(k) if v.fit is None else v.fit, v.bounds
                    )
                )
                for k, v in sorted(self.spec.base.items())
            },
            "effects": [
                {"name": cls.name, "params": {k: entry(s) for k, s in settings.items()}}
                for cls, settings in self.effects
            ],
        }

    @property
    def version_id(self) -> str:
        """First 8 hex digits of the SHA-256 of :meth:`canonical` as compact sorted JSON."""
        text = json.dumps(
            _no_negative_zero(self.canonical()), sort_keys=True, separators=(",", ":")
        )
        return hashlib.sha256(text.encode()).hexdigest()[:8]

    def build(self, case: BridgeCase) -> Model:
        """The :class:`Model` of this version for a base case (base values checked here)."""
        where = str(self.spec.path or "<model>")
        check_base(self.spec.base, where)
        declared = {p.name for p in base_params(case)}
        unknown = sorted(set(self.spec.base) - declared)
        if unknown:
            raise ModelFileError(
                f"{where}: base.{unknown[0]}: unknown base parameter"
                f"{suggest(unknown[0], declared)}; allowed: {sorted(declared)}"
            )
        base = {
            k: ParamSetting(e.value, BASE_FIT_DEFAULTS[k] if e.fit is None else e.fit, e.bounds)
            for k, e in self.spec.base.items()
        }
        try:
            return Model(case, list(self.effects), base=base, dx_m=self.spec.dx_m)
        except EffectError as exc:
            raise ModelFileError(f"{where}: {exc}") from None


def load_plugins(spec: ModelSpec) -> None:
    """Import the user modules a model file names, registering effects.

    A plugin is code that runs: only modules in the model file's folder or below it are
    imported (after links are followed); a path that leaves it (``../x.py``, an absolute
    path elsewhere, a link out) is refused.  Effects from anywhere else come from installed
    packages (entry-point group ``ballast.effects``).

    Raises
    ------
    ModelFileError
        A module outside the folder, missing, or failing to import.
    """
    root = (spec.path.parent if spec.path is not None else Path.cwd()).resolve()
    for rel in spec.plugins:
        path = (root / rel).resolve()
        if not path.is_relative_to(root):
            raise ModelFileError(
                f"{spec.path}: plugins: {rel!r} is outside the model file's folder {root} "
                "(a plugin is code that runs: put the module beside the model file, or "
                "install it as a package with a ballast.effects entry point)"
            )
        if not path.is_file():
            raise ModelFileError(f"{spec.path}: plugins: no such module {rel!r} (looked at {path})")
        name = f"ballast_plugin_{hashlib.sha256(str(path).encode()).hexdigest()[:12]}"
        if name in sys.modules:
            continue
        module_spec = importlib.util.spec_from_file_location(name, path)
        if module_spec is None or module_spec.loader is None:
            raise ModelFileError(f"{spec.path}: plugins: cannot import {rel!r}")
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[name] = module
        try:
            module_spec.loader.exec_module(module)
        except (Exception, SystemExit) as exc:  # a plugin that exits must not end the run
            del sys.modules[name]
            what = (
                f"called sys.exit({exc.code!r})"
                if isinstance(exc, SystemExit)
                else f"failed: {exc!r}"
            )
            raise ModelFileError(
                f"{spec.path}: plugins: importing {rel!r} ({path}) {what}"
            ) from None


#: Base parameters that are physically positive (a stiffness).
POSITIVE_BASE = ("EI_Nm2",)


def check_base(base: dict[str, ParamEntry], where: str) -> None:
    """``[base]`` names only base parameters, and a stiffness is > 0 (value and bounds).

    Raises
    ------
    ModelFileError
        Naming the file and the key.
    """
    known = set(BASE_FIT_DEFAULTS)
    for key, entry in base.items():
        if key not in known:
            raise ModelFileError(
                f"{where}: base.{key}: unknown base parameter{suggest(key, known)}; "
                f"allowed: {sorted(known)}"
            )
        if key not in POSITIVE_BASE:
            continue
        if entry.value is not None and not entry.value > 0:
            raise ModelFileError(f"{where}: base.{key}: must be > 0, got {entry.value!r}")
        if entry.bounds is not None and not entry.bounds[0] > 0:
            raise ModelFileError(
                f"{where}: base.{key}.bounds: the low bound must be > 0, got {entry.bounds[0]!r}"
            )


def resolve(spec: ModelSpec) -> ModelVersion:
    """Check a spec against the registry and fill every effect parameter's defaults.

    Raises
    ------
    ModelFileError
        Naming the file, the key, the allowed names or range, and what it got.
    """
    where = str(spec.path or "<model>")
    load_plugins(spec)
    effects = []
    for name, entries in spec.effects:
        try:
            cls = get_effect(name)
        except EffectError as exc:
            raise ModelFileError(f"{where}: effects.{name}: {exc}") from None
        declared = {p.name: p for p in cls.params}
        for key in entries:
            if key not in declared:
                raise ModelFileError(
                    f"{where}: effects.{name}.{key}: unknown parameter"
                    f"{suggest(key, set(declared))}; "
                    f"allowed: {sorted(declared) or 'none (this effect has no parameters)'}"
                )
        try:
            settings = {
                p.name: p.setting(f"effects.{name}.{p.name}", e.value, e.fit, e.bounds)
                for p in cls.params
                for e in [entries.get(p.name, ParamEntry())]
            }
        except EffectError as exc:
            raise ModelFileError(f"{where}: {exc}") from None
        effects.append((cls, settings))
    return ModelVersion(spec, tuple(effects))


def load_model_version(path: str | Path) -> ModelVersion:
    """Read, shape-check and resolve a model-version TOML file."""
    return resolve(read_model_spec(path))
