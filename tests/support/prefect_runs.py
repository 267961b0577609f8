"""What the Prefect end-to-end tests share (tests/e2e/, tests/flows/test_local_stack.py): the
deployment they run, its cheap calibration settings, the tables they check, and a call to the
Prefect server's REST API."""

from __future__ import annotations

import json
import urllib.request

DEPLOYMENT = "process-campaign/ballast"
#: the cheap calibration the end-to-end tests use
FAST = {
    "identify": False,
    "richardson": False,
    "n_refit": 1,
    "beam_modes": [1],
    "de_maxiter": 10,
    "de_popsize": 4,
}
TABLES = ("modes", "beam_updates", "calibrations", "diagnoses", "ledger")


def api_call(api_url: str, method: str, path: str, body: dict | None = None):
    """One JSON request to the Prefect server's API (``api_url`` ends in ``/api``)."""
    req = urllib.request.Request(
        f"{api_url}{path}",
        method=method,
        data=None if body is None else json.dumps(body).encode(),
        headers={"Content-Type": "application/json"},
    )
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.loads(r.read() or b"null")
