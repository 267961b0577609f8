"""campaign.toml: every problem at once, each with file, key, expected and found; fuzzing."""

import tomllib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from schemas.campaign import ManifestError, load_manifest, parse_manifest
from tests.support.campaigns import MANIFEST


def test_the_tiny_manifest_is_valid(tiny_campaign):
    m = load_manifest(tiny_campaign)
    assert (
        m.campaign.id == "tiny"
        and len(m.accelerometers) == 2
        and m.laser_by_channel()[2].id == "L2"
    )


def test_every_problem_is_reported_at_once(tiny_campaign):
    data = tomllib.loads(MANIFEST)
    data["bridge"]["span_mm"] = 20
    data["accelerometers"][1]["id"] = "A1"
    data["lasers"][0]["range_mm"] = 40
    data["passages"][0]["train"] = "express"
    data["passages"][0]["laser_files"] = ["../../etc/passwd"]
    data["passages"][1]["laser_files"] = ["laser/missing.csv"]
    data["passages"][1]["start"] = "2021-05-12T12:00:00Z"
    data["trains"]["t"]["vehicles"][0]["axle_loads_kN"] = [100]
    with pytest.raises(ManifestError) as info:
        parse_manifest(data, tiny_campaign, "campaign.toml")
    keys = {p.key: p for p in info.value.problems}
    assert set(keys) >= {
        "bridge.span_mm",
        "accelerometers[0].id",
        "lasers[0].range_mm",
        "passages[0].train",
        "passages[0].laser_files[0]",
        "passages[1].laser_files[0]",
        "passages[1]",
        "trains.t.vehicles[0].axle_loads_kN",
    }
    assert (
        keys["passages[0].train"].found == "'express'"
        and "(t)" in keys["passages[0].train"].expected
    )
    assert keys["passages[0].laser_files[0]"].expected == "a path inside the campaign folder"
    assert keys["accelerometers[0].id"].found == "'A1' 2 times"
    assert "campaign.toml: lasers[0].range_mm: expected" in str(info.value)


def test_missing_and_unreadable_manifest(tmp_path):
    with pytest.raises(ManifestError, match="no such file"):
        load_manifest(tmp_path)
    (tmp_path / "campaign.toml").write_text("[campaign\n")
    with pytest.raises(ManifestError, match="valid TOML"):
        load_manifest(tmp_path)


def test_bad_timezone_and_id(tiny_campaign):
    data = tomllib.loads(MANIFEST)
    data["campaign"]["timezone"] = "Mars/Olympus"
    data["campaign"]["id"] = "bad id!"
    with pytest.raises(ManifestError) as info:
        parse_manifest(data, tiny_campaign)
    keys = {p.key for p in info.value.problems}
    assert keys == {"campaign.timezone", "campaign.id"}


scalars = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=8))
tables = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=20,
)


@settings(max_examples=300, deadline=2000)
@given(
    st.dictionaries(
        st.sampled_from(
            ["campaign", "bridge", "accelerometers", "lasers", "passages", "trains", "x"]
        ),
        tables,
        max_size=6,
    )
)
def test_fuzz_only_manifest_errors(data):
    try:
        parse_manifest(data, Path("/nonexistent-campaign"))
    except ManifestError as exc:
        assert exc.problems
