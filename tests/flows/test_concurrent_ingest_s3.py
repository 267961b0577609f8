"""Issue 25 on the S3 store of the local stack (slow): two ``ballast ingest`` processes at once,
the rounds and checks of ``tests/storage/concurrency.py`` (20 rounds of each scenario), with
``--store s3://ballast/...`` on the stack's S3 service (``moto_server``, started and its bucket
made by ``flows/local_stack.py``'s own ``start_s3`` and ``create_bucket``, stopped by its PID).

The lease is then a Delta metadata commit on S3 (``conditional_put = etag``), the same
protocol as on a folder. Each test prints its rounds' times (a store that slowed down with its
past, as the two edits' store did before the lock table and the tables' logs were kept short,
shows as a later median above the earlier); the two edits' test also prints each table's log on
S3 after its rounds, and checks a load replays at most ``CHECKPOINT_EVERY`` commit files.
"""

from __future__ import annotations

import pytest

from flows import local_stack
from storage.delta import CHECKPOINT_EVERY, Store, arrow_filesystem, storage_options_from_env
from tests.storage.concurrency import edit, same_campaign_rounds, two_edit_rounds

pytestmark = pytest.mark.slow


@pytest.fixture
def s3_env(tmp_path):
    """The local stack's S3 service alone, with the store's bucket; the CLI's environment."""
    pytest.importorskip("moto.server", reason="moto[server] not installed (pip install '.[stack]')")
    state = tmp_path / "stack"
    (state / "logs").mkdir(parents=True)
    info = local_stack.new_info(state, 0)
    local_stack.save(state, info)
    try:
        local_stack.start_s3(info)
        local_stack.create_bucket(info)
        env = {
            **local_stack.base_env(),
            **{k: v for k, v in local_stack.client_env(info).items() if k.startswith("AWS_")},
            "BALLAST_FILES": str(tmp_path / "files"),
        }
        yield env
    finally:
        for service in info["services"].values():
            local_stack.stop(service)
        assert not [s for s in info["services"].values() if local_stack.alive(s)]


def _opener(env: dict, uri: str):
    opts = storage_options_from_env(env)
    return lambda: Store(uri, storage_options=opts)


def _logs(env: dict, uri: str) -> dict[str, tuple[int, int, int]]:
    """Each table's ``_delta_log`` on S3: files, bytes, commit files after the checkpoint."""
    from pyarrow import fs

    s3 = arrow_filesystem(storage_options_from_env(env))
    base = uri.split("://", 1)[1]
    out = {}
    for table in ("_locks/tiny", "raw/accel", "raw/laser", "results/qa", "results/runs"):
        infos = s3.get_file_info(fs.FileSelector(f"{base}/{table}/_delta_log"))
        names = [i.base_name for i in infos]
        marks = [int(n.split(".")[0]) for n in names if n.endswith(".checkpoint.parquet")]
        last = max(marks, default=-1)
        commits = [n for n in names if n.endswith(".json") and int(n[:-5]) > last]
        out[table] = (len(infos), sum(i.size for i in infos), len(commits))
    return out


def test_two_ingests_of_one_campaign_at_once_on_s3(s3_env, tiny_campaign, tmp_path):
    other = edit(tiny_campaign, tmp_path / "edit", 7)

    def store_for(k: int):
        uri = f"s3://{local_stack.BUCKET}/same-{k}"
        return uri, _opener(s3_env, uri)

    tally = same_campaign_rounds(tiny_campaign, other, store_for, s3_env)
    print(tally.line("same campaign, S3 store"))


def test_two_edits_ingested_0_3_s_apart_on_s3(s3_env, tiny_campaign, tmp_path):
    edits = [tiny_campaign, edit(tiny_campaign, tmp_path / "edit", 7)]
    uri = f"s3://{local_stack.BUCKET}/edits"
    tally = two_edit_rounds(edits, uri, _opener(s3_env, uri), s3_env)
    print(tally.line("two edits 0.3 s apart, S3 store"))
    logs = _logs(s3_env, uri)
    print("logs after the rounds (files, bytes, commits replayed by a load):", logs)
    assert max(n for _, _, n in logs.values()) <= CHECKPOINT_EVERY, logs
