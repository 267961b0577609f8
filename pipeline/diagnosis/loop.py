"""The loop of docs/diagnosis.md on one passage: calibrate a model version, diagnose it,
add the verdict's effect (or pair of effects) as the next version, calibrate that, until the
verdict is ``none`` or ``unexplained``.

``ballast model add`` writes :func:`add_effect`'s text; ``ballast demo`` runs
:func:`diagnose_until_done` on every passage and writes each round to the store.
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path

from pipeline.calibration.fit import Calibration, calibrate
from pipeline.diagnosis.diagnose import Diagnosis, diagnose
from pipeline.physics.effects import EffectError, get_effect
from pipeline.physics.model import BASE_FIT_DEFAULTS, BridgeCase, Model
from pipeline.physics.model_file import ModelVersion, resolve
from pipeline.signal.passage import PassageRecord
from schemas.model_spec import ModelFileError, ModelSpec, parse_model_spec

#: Verdicts that end the loop.
FINAL = ("none", "unexplained")


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float | int):
        return repr(float(v)) if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def _entry(e) -> str:
    parts = [f"value = {_toml_value(e.value)}", f"fit = {_toml_value(e.fit)}"]
    parts.append(f"bounds = {_toml_value(list(e.bounds))}")
    return "{ " + ", ".join(parts) + " }"


def add_effect(parent: ModelVersion, effect: str, out_path: str | Path) -> tuple[ModelVersion, str]:
    """The next model version: the parent's effects plus ``effect``, its parameters fitted.

    Parameters
    ----------
    parent : ModelVersion
        The parent version (its ``spec.path`` anchors relative plugin paths).
    effect : str
        A registered effect's name, or a diagnosis's pair verdict ``"a+b"`` (both added).
    out_path : path
        Where the new file will be written (plugin paths are made relative to it).

    Returns
    -------
    (ModelVersion, str)
        The resolved child (``parent`` set to the parent's version id) and its TOML text.

    Raises
    ------
    ModelFileError
        For an unknown effect or one the parent already has.
    """
    where = parent.spec.path or "<model>"
    added, freed = _parse_addition(parent, effect, where)
    spec = parent.spec
    out_path = Path(out_path)
    parent_dir = spec.path.parent if spec.path is not None else Path.cwd()
    rel = os.path.relpath(parent_dir.resolve(), out_path.parent.resolve())
    stem = spec.name or (spec.path.stem if spec.path is not None else "model")
    names = [cls.name for cls in added] + [f"free:{k}" for k in freed]
    lines = [
        f"name = {_toml_value(stem + ''.join('+' + n for n in names))}",
        f"parent = {_toml_value(parent.version_id)}",
    ]
    if spec.dx_m is not None:
        lines.append(f"dx_m = {_toml_value(spec.dx_m)}")
    if spec.plugins:
        lines.append(f"plugins = {_toml_value([str(Path(rel) / p) for p in spec.plugins])}")
    base = dict(spec.base or {})
    freed_base = [k.split(".", 1)[1] for k in freed if k.startswith("base.")]
    if base or freed_base:
        lines.append("[base]")
        for k, e in base.items():
            fields = {"value": e.value, "fit": e.fit or k in freed_base, "bounds": e.bounds}
            kept = ", ".join(
                f"{n} = {_toml_value(list(x) if n == 'bounds' else x)}"
                for n, x in fields.items()
                if x is not None
            )
            lines.append(f"{k} = {{ {kept} }}")
        lines.extend(f"{k} = {{ fit = true }}" for k in freed_base if k not in base)
    for c, settings in parent.effects:
        lines.append(f"[effects.{c.name}]")
        for k, s in settings.items():
            entry = replace(s, fit=True) if f"{c.name}.{k}" in freed else s
            lines.append(f"{k} = {_entry(entry)}")
    for cls in added:
        lines.append(f"[effects.{cls.name}]")
        for p in cls.params:
            lines.append(f"{p.name} = {{ value = {_toml_value(p.default)}, fit = true }}")
    text = "\n".join(lines) + "\n"
    return version_from_text(text, out_path), text


def _parse_addition(parent: ModelVersion, verdict: str, where) -> tuple[list, list[str]]:
    """The effects a verdict adds and the held parameters it frees (keys with a dot,
    :mod:`pipeline.diagnosis.held`); a clear error for an unknown effect, one the parent
    already has, or a parameter the parent does not hold."""
    added, freed = [], []
    held = _fit_flags(parent)
    for name in verdict.split("+"):
        if "." in name:
            if name not in held:
                raise ModelFileError(
                    f"{where}: cannot free {name!r}: the model has no such parameter"
                )
            if held[name]:
                raise ModelFileError(f"{where}: {name!r} is already fitted")
            freed.append(name)
            continue
        try:
            cls = get_effect(name)
        except EffectError as exc:
            raise ModelFileError(f"{where}: cannot add {name!r}: {exc}") from None
        if any(c.name == cls.name for c, _ in parent.effects) or cls in added:
            raise ModelFileError(f"{where}: the model already has {cls.name!r}")
        added.append(cls)
    return added, freed


def _fit_flags(version: ModelVersion) -> dict[str, bool]:
    """Whether each parameter of a version is fitted, by key (the base's from the file, else
    :data:`pipeline.physics.model.BASE_FIT_DEFAULTS`)."""
    base = version.spec.base or {}
    flags = {
        f"base.{k}": bool(base[k].fit) if k in base and base[k].fit is not None else default
        for k, default in BASE_FIT_DEFAULTS.items()
    }
    for cls, settings in version.effects:
        flags.update({f"{cls.name}.{k}": bool(s.fit) for k, s in settings.items()})
    return flags


def version_from_text(text: str, path: str | Path) -> ModelVersion:
    """Resolve a model file's text as if it were the file at ``path``."""
    path = Path(path)
    parsed = parse_model_spec(tomllib.loads(text), str(path))
    spec = ModelSpec(
        parsed.name, parsed.parent, parsed.dx_m, parsed.plugins, parsed.base, parsed.effects, path
    )
    return resolve(spec)


@dataclass
class Round:
    """One model version on one passage: its calibration and its diagnosis.

    ``text`` is the version's TOML when the loop made it (``None`` for the starting version).
    """

    version: ModelVersion
    model: Model
    calibration: Calibration
    diagnosis: Diagnosis
    text: str | None = None


def diagnose_until_done(
    version: ModelVersion,
    case: BridgeCase,
    record: PassageRecord,
    *,
    child_path: Callable[[ModelVersion, str], Path],
    calibration: Calibration | None = None,
    max_rounds: int = 5,
    seed: int = 0,
    identify: bool = True,
    time_varying: bool = True,
    progress: Callable[[str], None] | None = None,
    evidence: Mapping[str, Mapping[str, float]] | None = None,
    workers: int = 1,
) -> list[Round]:
    """Diagnose, add the verdict's effect, calibrate, until ``none`` or ``unexplained``.

    Parameters
    ----------
    version : ModelVersion
        The starting version (typically the base model).
    case : BridgeCase
        The passage's base case.
    record : PassageRecord
        The passage.
    child_path : callable
        ``child_path(parent, effect)``: where the next version's file will live (its plugins
        are made relative to it; the caller writes :attr:`Round.text` there).
    calibration : Calibration, optional
        The starting version's calibration; calibrated here without identifiability verdicts
        otherwise (as ``ballast diagnose`` does).
    max_rounds : int
        Diagnoses at most; the last round's verdict may then still name an effect.
    seed : int
        Seed of every search.
    identify : bool
        Give the added versions' calibrations identifiability verdicts (as ``ballast
        calibrate`` does).
    time_varying : bool
        Consider the time-stepping effects as candidates (their refits cost a minute each).
    progress : callable, optional
        Called with a short description before each stage.
    evidence : mapping, optional
        The structure's own evidence by effect, passed to every diagnosis
        (:func:`pipeline.diagnosis.diagnose.diagnose`).
    workers : int
        Processes each diagnosis spreads its refits over.

    Returns
    -------
    list of Round
        One per version diagnosed, in order; the errors are each version's calibrated error.
    """
    say = progress or (lambda _msg: None)
    model = version.build(case)
    if calibration is None:
        say(f"calibrate {version.name or version.version_id}")
        calibration = calibrate(model, record, identify=False, seed=seed)
    rounds: list[Round] = []
    text = None
    for i in range(max_rounds):
        say(f"diagnose {version.name or version.version_id}")
        d = diagnose(
            model,
            record,
            calibration,
            seed=seed,
            time_varying=time_varying,
            evidence=evidence,
            workers=workers,
        )
        rounds.append(Round(version, model, calibration, d, text))
        if d.verdict in FINAL or i == max_rounds - 1:
            break
        version, text = add_effect(version, d.verdict, child_path(version, d.verdict))
        model = version.build(case)
        start = d.best_refit.values if d.best_refit is not None else calibration.values
        say(f"calibrate {version.name or version.version_id}")
        calibration = calibrate(model, record, identify=identify, seed=seed, start_values=start)
    return rounds
