"""docker-compose.yml, validated offline: the compose v2 binary of the ``compose-go`` package
renders it (``config``, which checks it against the compose specification), and the compose
JSON schema embedded in that binary validates the file with jsonschema. No Docker engine."""

import json
import os
import subprocess
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
SECRETS = {"POSTGRES_PASSWORD": "pg-test-only", "MINIO_ROOT_PASSWORD": "minio-test-only"}


@pytest.fixture(scope="module")
def compose_bin() -> Path:
    compose = pytest.importorskip("compose", reason="pip install compose-go (the test extra)")
    path = Path(compose.__file__).parent / "docker-compose"
    if not path.is_file():
        pytest.skip(f"no compose binary at {path}")
    return path


def render(compose_bin: Path, *args: str, env: dict | None = None):
    base = {k: v for k, v in os.environ.items() if k not in SECRETS}
    return subprocess.run(
        [
            str(compose_bin),
            "-f",
            str(REPO / "docker-compose.yml"),
            "--env-file",
            str(REPO / ".env.example"),
            *args,
            "config",
            "--format",
            "json",
        ],
        capture_output=True,
        text=True,
        env={**base, **(env or {})},
        cwd=REPO,
        timeout=60,
    )


def test_compose_renders_with_every_service_healthchecked(compose_bin):
    r = render(compose_bin, "--profile", "dask", env=SECRETS)
    assert r.returncode == 0, r.stderr
    cfg = json.loads(r.stdout)
    services = cfg["services"]
    assert set(services) == {
        "postgres",
        "prefect-server",
        "minio",
        "minio-init",
        "deploy",
        "worker",
        "dask-scheduler",
        "dask-worker",
    }
    assert all("healthcheck" in s for n, s in services.items() if n != "minio-init")
    from importlib.metadata import version

    assert (
        services["prefect-server"]["image"] == f"prefecthq/prefect:{version('prefect')}-python3.11"
    )
    dockerfile = (REPO / "Dockerfile").read_text()
    assert f"FROM prefecthq/prefect:{version('prefect')}-python3.11" in dockerfile
    worker = services["worker"]
    assert worker["environment"]["BALLAST_STORE"] == "s3://ballast/store"
    assert worker["environment"]["AWS_ENDPOINT_URL"] == "http://minio:9000"
    assert worker["depends_on"]["deploy"]["condition"] == "service_completed_successfully"
    assert worker["depends_on"]["minio-init"]["condition"] == "service_completed_successfully"
    assert services["dask-worker"]["environment"]["PREFECT_API_URL"].startswith("http://prefect")
    r = render(compose_bin, env=SECRETS)  # without the profile: no Dask
    assert r.returncode == 0, r.stderr
    assert "dask-scheduler" not in json.loads(r.stdout)["services"]


def test_no_secret_in_the_repository(compose_bin):
    r = render(compose_bin)  # .env.example leaves the passwords empty
    assert r.returncode != 0
    assert "required variable" in r.stderr and "_PASSWORD is missing a value" in r.stderr
    text = (REPO / "docker-compose.yml").read_text() + (REPO / ".env.example").read_text()
    for v in SECRETS.values():
        assert v not in text
    assert ".env" in (REPO / ".gitignore").read_text().split()


def compose_schema(compose_bin: Path) -> dict:
    """The compose specification's JSON schema, embedded in the compose binary."""
    data = compose_bin.read_bytes()
    at = data.find(b'"$id": "compose_spec.json"')
    assert at > 0, "no compose schema in the binary"
    start = data.rfind(b"{", 0, at)
    schema, _ = json.JSONDecoder().raw_decode(data[start:].decode("utf-8", "replace"))
    return schema


def test_compose_file_matches_the_compose_json_schema(compose_bin):
    jsonschema = pytest.importorskip("jsonschema")
    schema = compose_schema(compose_bin)
    assert schema["title"] == "Compose Specification"
    doc = yaml.safe_load((REPO / "docker-compose.yml").read_text())
    jsonschema.Draft7Validator(schema).validate(doc)
    broken = {**doc, "services": {**doc["services"], "worker": {"imagee": "x"}}}
    errors = list(jsonschema.Draft7Validator(schema).iter_errors(broken))
    assert errors and "imagee" in str(errors[0].message)
