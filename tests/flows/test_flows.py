"""The flows without a server: the task runner setting, the deployments of ``ballast serve``
against prefect.yaml, cache keys from input contents; and (slow) a campaign on a Dask cluster
with a chunked Sobol sweep."""

from pathlib import Path

import pytest
import yaml

from flows.common import campaign_task_runner, content_key, folder_hash, model_file
from storage.delta import Store

REPO = Path(__file__).resolve().parents[2]


def test_the_task_runner_follows_the_environment():
    from prefect.task_runners import ProcessPoolTaskRunner, ThreadPoolTaskRunner
    from prefect_dask import DaskTaskRunner

    assert isinstance(campaign_task_runner({}), ThreadPoolTaskRunner)
    assert isinstance(
        campaign_task_runner({"BALLAST_TASK_RUNNER": "processes"}), ProcessPoolTaskRunner
    )
    dask = campaign_task_runner({"BALLAST_DASK_ADDRESS": "tcp://10.1.2.3:8786"})
    assert isinstance(dask, DaskTaskRunner) and dask.address == "tcp://10.1.2.3:8786"
    assert isinstance(campaign_task_runner({"BALLAST_DASK_ADDRESS": ""}), ThreadPoolTaskRunner)
    with pytest.raises(ValueError, match="BALLAST_TASK_RUNNER"):
        campaign_task_runner({"BALLAST_TASK_RUNNER": "gpu"})


def test_served_deployments_are_the_ones_prefect_yaml_registers(tmp_path):
    import importlib

    from flows.serve import deployments

    served = {(d.flow_name, d.name): d for d in deployments(str(tmp_path), "0 * * * *")}
    spec = yaml.safe_load((REPO / "prefect.yaml").read_text())
    registered = {}
    for d in spec["deployments"]:
        path, name = d["entrypoint"].split(":")
        module = importlib.import_module(path.removesuffix(".py").replace("/", "."))
        registered[(getattr(module, name).name, d["name"])] = d
        assert d["work_pool"]["name"] == "ballast-process"
    assert set(served) == set(registered)
    watch = served[("process-campaign", "watch")]
    assert watch.parameters == {"campaign_dir": str(tmp_path.resolve())}
    assert watch.schedules[0].schedule.cron == "0 * * * *"
    assert registered[("process-campaign", "watch")]["schedules"][0]["cron"]
    assert spec["prefect-version"] == __import__("prefect").__version__


def test_cache_keys_follow_input_contents(tmp_path):
    (tmp_path / "a.txt").write_text("one")
    h = folder_hash(tmp_path)
    assert folder_hash(tmp_path) == h
    (tmp_path / "a.txt").write_text("two")
    assert folder_hash(tmp_path) != h
    assert content_key("x", {"b": 1, "a": 2}) == content_key("x", {"a": 2, "b": 1})
    assert content_key("x", 1) != content_key("x", 2)


def test_default_model_file(tmp_path):
    store = Store(tmp_path)
    path = model_file(None, store)
    assert path == tmp_path / "models" / "base.toml" and "bridge_damping" in path.read_text()
    with pytest.raises(FileNotFoundError, match="parameter model"):
        model_file(str(tmp_path / "missing.toml"), store)


@pytest.mark.slow
def test_campaign_on_a_dask_cluster_with_a_chunked_sweep(tmp_path):
    from distributed import LocalCluster
    from prefect.testing.utilities import prefect_test_harness

    from flows.campaign import process_campaign
    from pipeline.synth.campaign import PassageSpec, SynthSpec, write_synthetic_campaign

    spec = SynthSpec(
        campaign_id="dask-span",
        ambient_minutes=3.0,
        passages=(PassageSpec("P1", 200.0, lead_s=1.0, tail_s=1.0),),
    )
    write_synthetic_campaign(tmp_path / "camp", tmp_path / "truth.json", spec, seed=4)
    store = str(tmp_path / "store")
    with (
        LocalCluster(n_workers=2, processes=False, dashboard_address=None) as cluster,
        prefect_test_harness(),
    ):
        runner = campaign_task_runner({"BALLAST_DASK_ADDRESS": cluster.scheduler_address})
        state = process_campaign.with_options(task_runner=runner)(
            str(tmp_path / "camp"),
            store=store,
            identify=False,
            richardson=False,
            n_refit=1,
            de_maxiter=10,
            de_popsize=4,
            beam_modes=[1],
            sobol_n=4,
            chunk_size=5,
            return_state=True,
        )
        assert state.is_completed(), state.message
        out = state.result()
        on_dask = {
            k: sum(v.state_counts.values()) for k, v in cluster.scheduler.task_prefixes.items()
        }
    assert out["sensitivity_rows"] == {"P1": 2}  # one fitted parameter (zeta), two outputs
    s = Store(store)
    assert s.read("ledger").num_rows == 1 and s.read("sensitivity").num_rows == 2
    # the passage and the sweep ran on the cluster: 4 (2 D + 2) = 16 runs in chunks of 5 are
    # 4 tasks, each with the same state transitions as the passage's one
    assert set(on_dask) == {"passage", "sweep_chunk"}
    assert on_dask["sweep_chunk"] == 4 * on_dask["passage"]
