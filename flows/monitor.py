"""``monitor-structure``: what changed between a structure's campaigns, after each campaign.

The deployment ``monitor-structure/ballast`` carries an event trigger (prefect.yaml and
:func:`flows.serve.deployments`, :data:`TRIGGER`): every ``prefect.flow-run.Completed`` event
of a ``process-campaign`` run starts it with that run's id. The flow reads the finished run's
``campaign_dir`` and ``store`` parameters, finds the structure of each campaign folder there
(``[campaign] structure`` in its ``campaign.toml``) and runs the monitoring stage
(:func:`stages.monitor.monitor`) on each structure's campaigns in the store, writing
``results/changes`` (docs/monitoring.md). It can also be run by hand with ``structure`` and
``store``.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from prefect import flow, get_run_logger
from prefect.states import Failed

from flows.common import open_store
from flows.stage_flows import _run_id
from pipeline.monitoring.compare import ALPHA
from stages.errors import StageInputError

#: The deployment's trigger: a ``process-campaign`` flow run completed.
TRIGGER = {
    "type": "event",
    "enabled": True,
    "match": {"prefect.resource.id": "prefect.flow-run.*"},
    "match_related": {"prefect.resource.role": "flow", "prefect.resource.name": "process-campaign"},
    "expect": ["prefect.flow-run.Completed"],
    "parameters": {"flow_run_id": "{{ event.resource.id }}"},
}


def campaign_structures(campaign_dir: str | Path) -> list[str]:
    """The structures of a campaign folder, or of the campaign folders in it (sorted)."""
    folder = Path(campaign_dir)
    tomls = [folder / "campaign.toml"] if (folder / "campaign.toml").is_file() else []
    tomls = tomls or sorted(folder.glob("*/campaign.toml"))
    out = set()
    for path in tomls:
        with path.open("rb") as f:
            structure = tomllib.load(f).get("campaign", {}).get("structure")
        if structure:
            out.add(structure)
    return sorted(out)


def finished_run_parameters(flow_run_id: str) -> dict:
    """The parameters of a flow run (``prefect.flow-run.<id>`` or the bare id)."""
    from prefect.client.orchestration import get_client

    run_id = flow_run_id.removeprefix("prefect.flow-run.")
    with get_client(sync_client=True) as client:
        return dict(client.read_flow_run(run_id).parameters)


@flow(name="monitor-structure")
def monitor_structure(
    structure: str | None = None,
    store: str | None = None,
    flow_run_id: str | None = None,
    alpha: float = ALPHA,
    temperature: bool = True,
    passages: bool = True,
):
    """Compare every campaign of the structure(s) and write ``results/changes``.

    Parameters
    ----------
    structure : str, optional
        The structure (``[campaign] structure``); default: those of the campaign folder of the
        ``process-campaign`` run ``flow_run_id``.
    store : str, optional
        Store folder or ``s3://`` URI (default: that run's, else ``$BALLAST_STORE``).
    flow_run_id : str, optional
        The finished ``process-campaign`` run (the trigger's ``prefect.flow-run.<id>``).
    alpha : float
        Family-wise false-alarm level per pair of campaigns.
    temperature : bool
        Fit the temperature trend where the manifests give the deck's temperature.
    passages : bool
        Add each pair's passage evidence (:class:`stages.monitor.MonitorSettings`).
    """
    from stages.monitor import MonitorSettings

    logger = get_run_logger()
    structures = [structure] if structure else []
    if flow_run_id:
        params = finished_run_parameters(flow_run_id)
        store = store or params.get("store")
        structures = structures or campaign_structures(params["campaign_dir"])
    if not structures:
        return Failed(message="no structure: give structure, or flow_run_id of process-campaign")
    settings = MonitorSettings(alpha=alpha, temperature=temperature, passages=passages)
    out = {}
    for name in structures:
        try:
            out[name] = _monitor_one(store, name, settings)
        except StageInputError as exc:
            return Failed(message=str(exc))
        logger.info("structure %s: %s", name, out[name])
    return out


def _monitor_one(store: str | None, structure: str, settings) -> dict:
    """The monitoring stage on one structure; what the flow run returns for it."""
    from stages.monitor import monitor

    result = monitor(open_store(store, _run_id()), structure, settings, run_id=_run_id())
    return {
        "campaigns": [c.campaign_id for c in result.monitoring.campaigns],
        "changed": {f"{p.before}->{p.after}": p.changed for p in result.monitoring.pairs},
        "rows_written": result.rows_written,
    }
