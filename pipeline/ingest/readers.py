"""The readers of the field formats behind one protocol, found by file name (as obspy finds
its readers): a table of the built-in ones, and more from installed packages (entry-point group
``ballast.readers``) or :func:`register_reader`.

A reader is a :class:`Reader`: its ``name`` (the ``kind`` a file is listed with), the files it
reads (``laser`` or ``accel``), a ``matches(path)`` test on the file name, a
``read(path, context)`` that returns a :class:`pipeline.ingest.records.ReadResult`, and the
``companions(path)`` files that shape the data (a sidecar), which enter the campaign's input
hash beside the file itself.  docs/design.md shows how to add one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pipeline.ingest.cbox import read_cbox
from pipeline.ingest.channels import read_obspy_channels, read_saf
from pipeline.ingest.miniseed import read_miniseed
from pipeline.ingest.records import IngestError, ReadResult
from pipeline.ingest.sensortool import read_sensortool

ENTRY_POINT_GROUP = "ballast.readers"
KINDS = ("laser", "accel")


@dataclass(frozen=True)
class ReadContext:
    """What a reader may need from the manifest for one file.

    Attributes
    ----------
    rel : str
        The file's path relative to the campaign folder (for messages and rows).
    lasers : dict
        Laser channel -> (laser id, range in mm).
    sensors : dict
        Accelerometer NSLC -> (sensor id, sensitivity in counts per m/s^2).
    channels : dict
        For a file the manifest names (``file``/``channel``): channel -> (id, sensitivity).
    timezone : str
        The campaign's time zone (for exports that carry local time).
    """

    rel: str
    lasers: dict = field(default_factory=dict)
    sensors: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    timezone: str = "UTC"


@dataclass(frozen=True)
class Reader:
    """One format's reader (see the module docstring)."""

    name: str
    kind: str
    matches: Callable[[Path], bool]
    read: Callable[[Path, ReadContext], ReadResult]
    companions: Callable[[Path], Sequence[Path]] = lambda path: ()
    #: for accelerometer files: True when the manifest must name the file and its channels
    #: (the streams carry no usable id)
    by_channel: bool = False


def _suffix(*endings: str) -> Callable[[Path], bool]:
    return lambda path: path.name.lower().endswith(endings)


def _cbox_sidecar(path: Path) -> list[Path]:
    sidecar = path.with_name(path.name[: -len(".bin")] + ".json")
    return [sidecar] if sidecar.is_file() else []


BUILT_IN = (
    Reader(
        "cbox",
        "laser",
        _suffix(".cbox.bin"),
        lambda path, c: read_cbox(path, c.lasers, rel=c.rel),
        companions=_cbox_sidecar,
    ),
    Reader(
        "sensortool",
        "laser",
        _suffix(".csv"),
        lambda path, c: read_sensortool(path, c.lasers, timezone=c.timezone, rel=c.rel),
    ),
    Reader(
        "saf",
        "accel",
        _suffix(".saf"),
        lambda path, c: read_saf(path, c.channels, rel=c.rel),
        by_channel=True,
    ),
    Reader(
        "evt",
        "accel",
        _suffix(".evt"),
        lambda path, c: read_obspy_channels(path, c.channels, rel=c.rel),
        by_channel=True,
    ),
    Reader(
        "obspy",
        "accel",
        lambda path: True,
        lambda path, c: read_obspy_channels(path, c.channels, rel=c.rel),
        by_channel=True,
    ),
    Reader(
        "miniseed",
        "accel",
        lambda path: True,
        lambda path, c: read_miniseed(path, c.sensors, rel=c.rel),
    ),
)

_REGISTERED: list[Reader] = []
_LOADED = False


def register_reader(reader: Reader) -> Reader:
    """Add a reader; it is tried before the built-in ones (so it may take a suffix they
    would)."""
    if reader.kind not in KINDS:
        raise ValueError(
            f"reader {reader.name!r}: kind must be one of {KINDS}, got {reader.kind!r}"
        )
    if any(r.name == reader.name for r in (*_REGISTERED, *BUILT_IN)):
        raise ValueError(f"a reader named {reader.name!r} is already registered")
    _REGISTERED.append(reader)
    return reader


def _load_entry_points() -> None:
    global _LOADED
    if _LOADED:
        return
    _LOADED = True
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        reader = ep.load()
        if not isinstance(reader, Reader):
            raise IngestError(
                f"entry point {ep.name!r} ({ENTRY_POINT_GROUP}) is not a pipeline.ingest.readers"
                f".Reader: {reader!r}"
            )
        if all(r.name != reader.name for r in _REGISTERED):
            register_reader(reader)


def readers() -> list[Reader]:
    """Every reader in the order they are tried: registered ones, then the built-in ones."""
    _load_entry_points()
    return [*_REGISTERED, *BUILT_IN]


def reader_for(path: Path, kind: str, *, by_channel: bool = False) -> Reader:
    """The first reader of ``kind`` files whose name test takes ``path`` (for accelerometer
    files, among those that read by channel when the manifest names the file).

    Raises
    ------
    IngestError
        No reader takes the file.
    """
    for r in readers():
        if r.kind == kind and (kind != "accel" or r.by_channel == by_channel) and r.matches(path):
            return r
    names = ", ".join(r.name for r in readers() if r.kind == kind)
    raise IngestError(f"{path.name}: no {kind} reader takes this file (readers: {names})")
