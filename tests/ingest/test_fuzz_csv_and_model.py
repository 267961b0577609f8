"""Fuzzing the sensorTOOL reader and the model-file loader, as the C-Box parser's: on any input
they return data or raise their documented error (naming the file), never anything else."""

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.ingest.records import IngestError
from pipeline.ingest.sensortool import read_sensortool
from pipeline.physics.effects import EffectError
from pipeline.physics.model_file import load_model_version
from pipeline.synth.formats import write_sensortool
from schemas.model_spec import ModelFileError
from tests.support.campaigns import T0, tiny_signals

LASERS = {1: ("L1", 50.0), 2: ("L2", 50.0)}
FUZZ = settings(max_examples=150, deadline=3000, suppress_health_check=[HealthCheck.too_slow])


def _clean_csv() -> str:
    with tempfile.TemporaryDirectory() as d:
        return write_sensortool(
            Path(d) / "p.csv", tiny_signals(60, 1), t0_ns=T0, jitter_ms=0.8
        ).read_text()


CLEAN = _clean_csv()


def _read_csv(text: str):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "p.csv"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        try:
            r = read_sensortool(path, LASERS, rel="p.csv")
        except IngestError as exc:
            assert str(exc).startswith("p.csv:"), exc
            return None
    for s in r.streams:
        assert len(s.t_ns) == len(s.raw) == len(s.value) == len(s.status)
        assert np.all(np.isnan(s.value) | (s.status == "ok"))
    return r


@FUZZ
@given(st.text(max_size=3000))
def test_random_text(text):
    _read_csv(text)


@FUZZ
@given(st.data())
def test_mutated_exports(data):
    lines = CLEAN.splitlines()
    alphabet = st.sampled_from([*"0123456789;,.-+eE \tnaNinf", "no target", ""])
    for _ in range(data.draw(st.integers(1, 6))):
        i = data.draw(st.integers(0, len(lines) - 1))
        how = data.draw(st.sampled_from(["cell", "drop", "repeat", "swap"]))
        if how == "cell":
            cells = lines[i].split(";")
            j = data.draw(st.integers(0, len(cells) - 1))
            cells[j] = "".join(data.draw(st.lists(alphabet, max_size=6)))
            lines[i] = ";".join(cells)
        elif how == "drop":
            del lines[i]
        elif how == "repeat":
            lines.insert(i, lines[i])
        else:
            k = data.draw(st.integers(0, len(lines) - 1))
            lines[i], lines[k] = lines[k], lines[i]
        if not lines:
            break
    _read_csv("\n".join(lines) + "\n")


VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**20), 10**20),
    st.booleans(),
    st.text(max_size=8),
)
ENTRY = st.one_of(
    VALUES,
    st.fixed_dictionaries(
        {},
        optional={
            "value": VALUES,
            "fit": st.one_of(st.booleans(), VALUES),
            "bounds": st.lists(VALUES, max_size=3),
            "unit": st.just("m"),
        },
    ),
)
KEYS = st.sampled_from(["EI_Nm2", "EI_kNm2", "t_entry_s", "offset_m", "zeta", "kf_Pa", "x"])
EFFECTS = st.sampled_from(["bridge_damping", "ballast_coupling", "sensor_drift", "magic"])


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return {"nan": "nan", "inf": "inf", "-inf": "-inf"}.get(repr(value), repr(value))
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"


@FUZZ
@given(
    base=st.dictionaries(KEYS, ENTRY, max_size=3),
    effects=st.dictionaries(EFFECTS, st.dictionaries(KEYS, ENTRY, max_size=2), max_size=3),
    dx=st.one_of(st.none(), VALUES),
    plugins=st.lists(st.sampled_from(["../x.py", "/etc/passwd", "none.py", 3]), max_size=2),
)
def test_model_files(base, effects, dx, plugins):
    lines = [] if dx is None else [f"dx_m = {_toml(dx)}"]
    if plugins:
        lines.append(f"plugins = {_toml(plugins)}")
    lines.append("[base]")
    lines += [f"{k} = {_toml(v)}" for k, v in base.items()]
    for name, params in effects.items():
        lines.append(f"[effects.{name}]")
        lines += [f"{k} = {_toml(v)}" for k, v in params.items()]
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "m.toml"
        path.write_text("\n".join(lines) + "\n")
        try:
            version = load_model_version(path)
        except (ModelFileError, EffectError) as exc:
            assert str(path) in str(exc), exc
            return
    values = [s.value for _, settings in version.effects for s in settings.values()]
    assert np.isfinite(values).all()
