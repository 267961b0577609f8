"""The campaign manifest, ``campaign.toml`` (docs/formats.md section 2).

:func:`load_manifest` validates the whole file and the folder around it and reports every
problem at once, each with the file, the key path, what was expected and what was found.
Paths in the manifest are relative to the campaign folder and must stay inside it.
"""

from __future__ import annotations

import tomllib
from collections import Counter
from datetime import date as Date
from datetime import datetime
from pathlib import Path
from typing import Annotated, Any, Literal
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

from pydantic import (
    AwareDatetime,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
)

ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]*$"
NSLC_PATTERN = r"^[A-Za-z0-9]{0,2}\.[A-Za-z0-9]{1,5}\.[A-Za-z0-9-]{0,2}\.[A-Za-z0-9]{3}$"
#: optoNCDT 1420 measuring ranges (mm).
ILD1420_RANGES_MM = (10, 25, 50, 100, 200, 500)

#: The fastest a train has run (574.8 km/h, TGV V150, 2007), rounded up: a faster passage
#: speed is a typing error (m/s for km/h, an exponent), not a measurement.
MAX_SPEED_KMH = 600.0

Id = Annotated[str, Field(pattern=ID_PATTERN)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class CampaignInfo(_Strict):
    """``[campaign]``."""

    id: Id
    structure: str
    timezone: str = "UTC"
    date: Date | None = None
    """The campaign's date (ISO 8601, ``2021-05-12``): orders a structure's campaigns
    (``ballast monitor``; campaigns without one follow, by id)."""
    deck_temperature_C: Annotated[float, Field(ge=-60, le=80, allow_inf_nan=False)] | None = None
    """The deck's temperature during the ambient record (degrees C), for the temperature trend
    of ``ballast monitor`` (docs/monitoring.md)."""

    @field_validator("timezone")
    @classmethod
    def _known_zone(cls, v: str) -> str:
        try:
            ZoneInfo(v)
        except (ZoneInfoNotFoundError, ValueError, OSError):
            raise ValueError(f"an IANA time zone such as 'Europe/Rome', got {v!r}") from None
        return v


class Track(_Strict):
    """``[bridge.track]``: the rails, for the track-bridge model."""

    mass_per_length_kg_m: Positive
    EI_Nm2: Positive


class Bridge(_Strict):
    """``[bridge]``: priors of an equivalent Euler-Bernoulli beam."""

    span_m: Positive
    mass_per_length_kg_m: Positive
    EI_Nm2: Positive | None = None
    track: Track | None = None


class Accelerometer(_Strict):
    """One ``[[accelerometers]]`` axis."""

    id: Id
    nslc: Annotated[str, Field(pattern=NSLC_PATTERN)] | None = None
    x_m: Finite
    y_m: Finite = 0.0
    direction: Literal["x", "y", "z"] = "z"
    sensitivity_counts_per_ms2: Positive
    file: str | None = None
    channel: Annotated[int, Field(ge=0)] | None = None


class Laser(_Strict):
    """One ``[[lasers]]`` entry."""

    id: Id
    channel: Annotated[int, Field(ge=1, le=2)]
    x_m: Finite
    y_m: Finite = 0.0
    range_mm: Literal[10, 25, 50, 100, 200, 500]
    sign: Literal[1, -1] = 1


class Passage(_Strict):
    """One ``[[passages]]`` entry: laser files, an optional window, the train."""

    id: Id
    laser_files: Annotated[list[str], Field(min_length=1)]
    start: AwareDatetime | None = None
    end: AwareDatetime | None = None
    speed_kmh: Annotated[float, Field(gt=0, le=MAX_SPEED_KMH, allow_inf_nan=False)]
    direction: Literal["+x", "-x"] = "+x"
    train: str


class Vehicle(_Strict):
    """A vehicle of a ``[trains.NAME]`` table (loads in kN)."""

    name: str = ""
    length_m: Positive
    axle_offsets_m: Annotated[list[Finite], Field(min_length=1)]
    axle_loads_kN: Annotated[
        list[Annotated[float, Field(ge=0, allow_inf_nan=False)]], Field(min_length=1)
    ]
    repeat: Annotated[int, Field(ge=1)] = 1


class TrainSpec(_Strict):
    """``[trains.NAME]``."""

    weights_known: bool = True
    vehicles: Annotated[list[Vehicle], Field(min_length=1)]


class Manifest(_Strict):
    """The whole ``campaign.toml``."""

    campaign: CampaignInfo
    bridge: Bridge
    accelerometers: list[Accelerometer] = []
    lasers: list[Laser] = []
    passages: list[Passage] = []
    trains: dict[str, TrainSpec] = {}

    def laser_by_channel(self) -> dict[int, Laser]:
        """Lasers by C-Box input / CSV ``DistanceN`` number."""
        return {laser.channel: laser for laser in self.lasers}


class Problem(BaseModel):
    """One thing wrong with a campaign folder."""

    file: str
    key: str
    expected: str
    found: str

    def __str__(self) -> str:
        return f"{self.file}: {self.key}: expected {self.expected}, found {self.found}"


class ManifestError(ValueError):
    """Every problem of a campaign folder, reported at once."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = problems
        lines = "\n".join(f"  - {p}" for p in problems)
        super().__init__(f"{len(problems)} problem(s) in the campaign folder:\n{lines}")


def _key(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def _found(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _from_pydantic(exc: ValidationError, file: str) -> list[Problem]:
    problems = []
    for err in exc.errors(include_url=False):
        if err["type"] == "extra_forbidden":
            expected = "no such key (unknown keys are errors)"
        elif err["type"] == "missing":
            expected = "this key (it is required)"
        else:
            expected = err["msg"].removeprefix("Value error, ").removeprefix("Input should be ")
        found = "nothing" if err["type"] == "missing" else _found(err.get("input"))
        problems.append(Problem(file=file, key=_key(err["loc"]), expected=expected, found=found))
    return problems


def _inside(folder: Path, rel: str) -> Path | None:
    path = (folder / rel).resolve()
    try:
        path.relative_to(folder.resolve())
    except ValueError:
        return None
    return path


def _as_time(value: Any) -> datetime | None:
    if isinstance(value, str):
        try:
            return datetime.fromisoformat(value)
        except ValueError:
            return None
    return value if isinstance(value, datetime) else None


def _cross_checks(data: dict[str, Any], folder: Path, file: str) -> list[Problem]:
    """Checks across entries, run on the raw table so they report even when fields fail."""
    problems: list[Problem] = []

    def add(key: str, expected: str, found: str) -> None:
        problems.append(Problem(file=file, key=key, expected=expected, found=found))

    def entries(key: str) -> list[dict[str, Any]]:
        value = data.get(key)
        return [e for e in value if isinstance(e, dict)] if isinstance(value, list) else []

    def hashable(v: Any) -> Any:
        return v if isinstance(v, str | int | float | bool | type(None)) else repr(v)

    for table in ("accelerometers", "lasers", "passages"):
        ids = [hashable(e.get("id")) for e in entries(table)]
        for dup, n in Counter(ids).items():
            if dup is not None and n > 1:
                add(
                    f"{table}[{ids.index(dup)}].id",
                    "ids unique in the campaign",
                    f"{dup!r} {n} times",
                )
    accels = entries("accelerometers")
    nslcs = [hashable(a.get("nslc")) for a in accels if a.get("nslc")]
    for dup, n in Counter(nslcs).items():
        if n > 1:
            add(
                f"accelerometers[{nslcs.index(dup)}].nslc",
                "one sensor per stream id",
                f"{dup!r} {n} times",
            )
    for i, a in enumerate(accels):
        if not a.get("nslc") and a.get("file") is None:
            add(f"accelerometers[{i}]", "an nslc, or a file and channel (EVT, SAF)", "neither")
        if isinstance(a.get("file"), str) and _inside(folder, a["file"]) is None:
            add(f"accelerometers[{i}].file", "a path inside the campaign folder", repr(a["file"]))
    lasers = entries("lasers")
    channels = [hashable(x.get("channel")) for x in lasers]
    for dup, n in Counter(channels).items():
        if dup is not None and n > 1:
            add(
                f"lasers[{channels.index(dup)}].channel",
                "one laser per input",
                f"{dup!r} {n} times",
            )
    span = data.get("bridge", {}).get("span_m") if isinstance(data.get("bridge"), dict) else None
    for table, group in (("accelerometers", accels), ("lasers", lasers)):
        for i, e in enumerate(group):
            x = e.get("x_m")
            if isinstance(span, int | float) and isinstance(x, int | float) and not 0 <= x <= span:
                add(f"{table}[{i}].x_m", f"a position in [0, {span}] m (on the span)", repr(x))
    trains = data.get("trains", {}) if isinstance(data.get("trains"), dict) else {}
    for i, p in enumerate(entries("passages")):
        if p.get("train") is not None and hashable(p.get("train")) not in trains:
            add(
                f"passages[{i}].train",
                f"a key of [trains] ({', '.join(sorted(trains)) or 'none defined'})",
                repr(p.get("train")),
            )
        for j, rel in enumerate(
            p.get("laser_files", []) if isinstance(p.get("laser_files"), list) else []
        ):
            path = _inside(folder, str(rel))
            if path is None:
                add(
                    f"passages[{i}].laser_files[{j}]",
                    "a path inside the campaign folder",
                    repr(rel),
                )
            elif not path.is_file():
                add(f"passages[{i}].laser_files[{j}]", "an existing file", f"no file at {rel!r}")
        start, end = _as_time(p.get("start")), _as_time(p.get("end"))
        if isinstance(start, datetime) and isinstance(end, datetime):
            try:
                if end <= start:
                    add(
                        f"passages[{i}].end",
                        f"a time after start ({start.isoformat()})",
                        end.isoformat(),
                    )
            except TypeError:
                pass
        if (start is None) != (end is None):
            add(f"passages[{i}]", "both start and end, or neither", "only one of them")
    for name, t in trains.items():
        if not isinstance(t, dict):
            continue
        for k, v in enumerate(t.get("vehicles", []) if isinstance(t.get("vehicles"), list) else []):
            if not isinstance(v, dict):
                continue
            offs, loads = v.get("axle_offsets_m"), v.get("axle_loads_kN")
            if isinstance(offs, list) and isinstance(loads, list) and len(offs) != len(loads):
                add(
                    f"trains.{name}.vehicles[{k}].axle_loads_kN",
                    f"one load per axle offset ({len(offs)})",
                    f"{len(loads)} loads",
                )
            length = v.get("length_m")
            if isinstance(offs, list) and isinstance(length, int | float):
                for x in offs:
                    if isinstance(x, int | float) and not 0 <= x <= length:
                        add(
                            f"trains.{name}.vehicles[{k}].axle_offsets_m",
                            f"offsets in [0, {length}] m (within the vehicle)",
                            repr(x),
                        )
    return problems


def parse_manifest(data: dict[str, Any], folder: Path, file: str = "campaign.toml") -> Manifest:
    """Validate a parsed manifest against its folder, every problem in one ManifestError."""
    problems: list[Problem] = []
    manifest = None
    try:
        manifest = Manifest.model_validate(data)
    except ValidationError as exc:
        problems.extend(_from_pydantic(exc, file))
    problems.extend(_cross_checks(data, folder, file))
    if problems or manifest is None:
        raise ManifestError(problems)
    return manifest


def load_manifest(folder: str | Path) -> Manifest:
    """Read and validate ``FOLDER/campaign.toml``.

    Raises
    ------
    ManifestError
        With every problem found, each naming the file and key.
    """
    folder = Path(folder)
    path = folder / "campaign.toml"
    if not path.is_file():
        raise ManifestError(
            [
                Problem(
                    file=str(path), key="(file)", expected="a campaign.toml", found="no such file"
                )
            ]
        )
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ManifestError(
            [Problem(file=str(path), key="(file)", expected="valid TOML", found=str(exc))]
        ) from None
    return parse_manifest(data, folder, str(path))
