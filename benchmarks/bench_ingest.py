"""Benchmark: ingest of a 20-minute, 14-channel, 200 Hz record plus 10 minutes of two lasers
at 1000 Hz (a synthetic campaign in the real formats).

Measures, in one run: reading (miniSEED through obspy, the C-Box and CSV readers), the Delta /
Parquet sample tables, the MCAP archive, and the whole ``ballast ingest``; baselines timed in
the same run: ``pyarrow.parquet.write_table`` of the same arrays, and the MCAP writer fed with
protobuf messages serialised one by one by the ``protobuf`` library (on a subset, per sample).

Run by hand: ``python benchmarks/bench_ingest.py [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from pipeline.ingest.campaign import read_campaign
from pipeline.synth.campaign import PassageSpec, SynthSpec, write_synthetic_campaign
from storage.delta import Store
from storage.mcap_archive import sample_schema, write_archive
from storage.raw import samples_table, write_campaign


def _protobuf_baseline(campaign, n: int, out: Path) -> float:
    """Seconds per sample writing ``n`` samples with per-message protobuf serialisation."""
    from mcap.writer import CompressionType, Writer

    fds = descriptor_pb2.FileDescriptorSet.FromString(sample_schema())
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fds.file[0])
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName("ballast.Sample"))
    s = campaign.streams[0]
    t0 = time.perf_counter()
    with out.open("wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start()
        sid = w.register_schema("ballast.Sample", "protobuf", sample_schema())
        cid = w.register_channel("/x", "protobuf", sid)
        for k in range(n):
            msg = cls(
                t_ns=int(s.t_ns[k]), raw=int(s.raw[k]), value=float(s.value[k]), status=s.status[k]
            )
            w.add_message(cid, int(s.t_ns[k]), msg.SerializeToString(), int(s.t_ns[k]))
        w.finish()
    return (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        spec = SynthSpec(
            ambient_minutes=20.0,
            passages=(
                PassageSpec("P1", 110.0, tail_s=294.0),
                PassageSpec("P2", 96.0, fmt="csv", tail_s=293.0),
            ),
        )
        write_synthetic_campaign(root / "camp", root / "truth.json", spec, seed=1)
        t0 = time.perf_counter()
        c = read_campaign(root / "camp")
        t_read = time.perf_counter() - t0
        n_accel = sum(len(s) for s in c.streams if s.kind == "accel")
        n_laser = sum(len(s) for s in c.streams if s.kind == "laser")
        t0 = time.perf_counter()
        tables = {k: samples_table(c, k) for k in ("accel", "laser")}
        t_arrow = time.perf_counter() - t0
        t0 = time.perf_counter()
        for k, tab in tables.items():
            pq.write_table(tab, root / f"{k}.parquet")
        t_parquet = time.perf_counter() - t0
        store = Store(root / "store")
        t0 = time.perf_counter()
        write_campaign(store, c)
        t_delta = time.perf_counter() - t0
        t0 = time.perf_counter()
        path, _ = write_archive(store.root, c)
        t_mcap = time.perf_counter() - t0
        mcap_bytes = path.stat().st_size
        base_per_sample = _protobuf_baseline(c, 200_000, root / "base.mcap")
        t0 = time.perf_counter()
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "ballast",
                "ingest",
                str(root / "camp"),
                "--store",
                str(root / "store2"),
                "--json",
            ],
            capture_output=True,
            text=True,
        )
        t_cli = time.perf_counter() - t0
        assert r.returncode == 0, r.stderr
    n = n_accel + n_laser
    out = {
        "samples": n,
        "accel_samples": n_accel,
        "laser_samples": n_laser,
        "read_s": t_read,
        "read_samples_per_s": n / t_read,
        "tables_s": t_arrow + t_delta,
        "delta_samples_per_s": n / (t_arrow + t_delta),
        "parquet_baseline_samples_per_s": n / (t_arrow + t_parquet),
        "mseed_to_parquet_samples_per_s": n_accel / (t_read + t_arrow + t_delta),
        "mcap_s": t_mcap,
        "mcap_samples_per_s": n / t_mcap,
        "mcap_bytes_per_sample": mcap_bytes / n,
        "mcap_protobuf_baseline_samples_per_s": 1 / base_per_sample,
        "ingest_cli_s": t_cli,
        "machine": {"cores": os.cpu_count()},
    }
    if args.json:
        print(json.dumps(out))
        return
    for k, v in out.items():
        print(f"{k:>38}: {v:,.3f}" if isinstance(v, float) else f"{k:>38}: {v}")


if __name__ == "__main__":
    main()
