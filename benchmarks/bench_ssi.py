"""Benchmark: our SSI-COV against pyOMA2 (``pyoma-2``) and koma (``koma-python``) on the same
records: time, peak memory, and the identified f, zeta and MAC side by side.

Records: a synthetic 14-channel, 20-minute, 200 Hz record with known modes (two bending, two
torsion, the close pair at 8.61 and 9.0 Hz), and the real Palisaden record (6 channels, 90
minutes, 100 Hz) of the shared data folder. Two rounds:

- ``fixed``: the same given settings for everyone: decimation to 100 Hz (20 Hz for
  Palisaden), block rows 15 (30), orders up to 30, uncertainty from 70 blocks;
- ``auto``: ours chooses its settings from the record (``identify_modes`` without options:
  the spectrum, the order search and the uncertainty are all in its time); the peers then
  run with the settings ours chose (decimation, block rows, largest order, blocks).

pyOMA2 computes the uncertainty (``calc_unc`` with ``nb`` blocks); koma has none. pyOMA2 and
koma select modes by hand (``mpe`` at given frequencies, here the truth's), ours
automatically. Every tool runs with the same number of BLAS threads (``--blas-threads``).

Run by hand: ``pip install pyoma-2 koma-python`` (the ``bench`` extra), then
``python benchmarks/bench_ssi.py [--json] [--blas-threads 1]``.
"""

from __future__ import annotations

import argparse
import json
import time
import tracemalloc
from pathlib import Path

import numpy as np
import scipy.signal
from threadpoolctl import threadpool_limits

from pipeline.oma.estimator import SSICov
from pipeline.oma.identify import identify_modes
from pipeline.oma.ssi import mac
from pipeline.synth.ambient import DECK_MODES as MODES
from pipeline.synth.ambient import chain_records, two_rows

X, Y, _ = two_rows()


def timed(fn):
    tracemalloc.start()
    t0 = time.perf_counter()
    out = fn()
    dt = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return out, dt, peak / 2**20


def ours(y, fs, i, order, dec, band, nb=70):
    e = SSICov(i=i, max_order=order, n_blocks=nb, decimate=dec, band_Hz=band).fit(y, fs)
    return [(m.f_Hz, m.zeta, m.shape_complex, m.f_std_Hz) for m in e.modes_]


def ours_auto(y, fs):
    r = identify_modes(y, fs, [str(k) for k in range(len(y))], np.zeros(len(y)))
    return [(m.f_Hz, m.zeta, m.shape_complex, m.f_std_Hz) for m in r.modes], r.settings


def pyoma(y, fs, i, order, dec, band, nb, sel):
    from pyoma2.algorithms import SSI, SSIRunParams
    from pyoma2.setup import SingleSetup

    y2 = scipy.signal.sosfiltfilt(
        scipy.signal.butter(4, band, "bandpass", fs=fs, output="sos"), y, axis=1
    )
    ss = SingleSetup(y2.T.copy(), fs)
    if dec > 1:
        ss.decimate_data(q=dec)
    alg = SSI(
        name="ssi",
        run_params=SSIRunParams(br=i, method="cov", ordmax=order, step=2, calc_unc=True, nb=nb),
    )
    ss.add_algorithms(alg)
    ss.run_all()
    ss.mpe("ssi", sel_freq=list(sel), order_in=order)
    r = alg.result
    return [
        (float(f), float(x), np.asarray(p), float(s))
        for f, x, p, s in zip(
            r.Fn,
            r.Xi,
            np.asarray(r.Phi).T,
            r.Fn_std if r.Fn_std is not None else [np.nan] * len(r.Fn),
            strict=False,
        )
    ]


def koma_run(y, fs, i, order, dec, band, nb, sel):
    import koma.oma as ko

    y2 = scipy.signal.sosfiltfilt(
        scipy.signal.butter(4, band, "bandpass", fs=fs, output="sos"), y, axis=1
    )
    if dec > 1:
        y2 = scipy.signal.decimate(y2, dec, axis=1, zero_phase=True)
    lam, phi, orders = ko.covssi(y2.T, fs / dec, i, list(range(2, order + 1, 2)), showinfo=False)
    f = np.abs(lam) / (2 * np.pi)
    z = -np.real(lam) / np.abs(lam)
    out = []
    for s in sel:  # the pole of the highest order nearest each selected frequency
        k = [j for j in np.argsort(np.abs(f - s)) if abs(f[j] - s) / s < 0.05 and 0 < z[j] < 0.2]
        if k:
            j = max(k[:10], key=lambda j: orders[j])
            out.append((float(f[j]), float(z[j]), phi[:, j], float("nan")))
    return out


def compare(name, res, truth):
    rows = []
    for t_f, t_z, t_shape in truth:
        if not res:
            rows.append(None)
            continue
        f, z, shape, std = min(res, key=lambda r: abs(r[0] - t_f))
        rows.append(
            {
                "f_Hz": f,
                "f_err": f / t_f - 1,
                "zeta": z,
                "zeta_err": (z / t_z - 1) if t_z else None,
                "mac": mac(shape, t_shape) if t_shape is not None else None,
                "f_std_Hz": std,
            }
        )
    return rows


def run_case(y, fs, i, order, dec, band, nb, tr) -> dict:
    """Ours and the peers on one record with the given settings."""
    sel = [t[0] for t in tr]
    row = {"settings": {"i": i, "max_order": order, "decimate": dec, "n_blocks": nb}}
    common = (y, fs, i, order, dec, band)
    for tool, fn, extra in (
        ("ballast", ours, (nb,)),
        ("pyoma2", pyoma, (nb, sel)),
        ("koma", koma_run, (nb, sel)),
    ):
        try:
            res, dt, mem = timed(lambda fn=fn, args=(*common, *extra): fn(*args))
            row[tool] = {"s": dt, "peak_MiB": mem, "modes": compare(tool, res, tr)}
        except Exception as exc:  # a peer that fails is reported, not hidden
            row[tool] = {"error": repr(exc)[:300]}
    return row


def auto_case(y, fs, band, tr) -> dict:
    """Ours with its automatic settings; the peers with the settings it chose."""
    (res, settings), dt, mem = timed(lambda: ours_auto(y, fs))
    s = settings
    row = run_case(y, fs, s["i"], s["max_order"], s["decimate"], band, s["n_blocks"], tr)
    row["ballast_fixed_at_auto_settings"] = row.pop("ballast")
    row["ballast"] = {"s": dt, "peak_MiB": mem, "modes": compare("ballast", res, tr)}
    row["settings"]["choices"] = s["choices"]
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--blas-threads", type=int, default=1, help="BLAS threads for every tool")
    args = ap.parse_args()
    rec = chain_records(
        MODES,
        X,
        Y,
        19.85,
        fs_hz=200.0,
        n=200 * 1200,
        offset_s=0.0,
        chain_of=np.repeat([0, 1], 7),
        noise_ms2=2e-5,
        rng=np.random.default_rng(5),
    )
    truth = [(m.f_Hz, m.zeta, m.shape(X, Y, 19.85)) for m in MODES]
    cases = {"synthetic": (rec, 200.0, 15, 30, 2, (0.3, 40.0), truth)}
    pal = (
        Path(__file__).resolve().parents[1].parent
        / "shared"
        / "data"
        / "palisaden"
        / "Palisaden_dataset.npy"
    )
    if pal.exists():
        cases["palisaden"] = (
            np.load(pal).T,
            100.0,
            30,
            30,
            5,
            (0.1, 8.0),
            [(1.882, 0.015, None), (2.421, 0.015, None), (2.689, 0.015, None)],
        )
    report = {}
    with threadpool_limits(limits=args.blas_threads, user_api="blas"):
        for name, (y, fs, i, order, dec, band, tr) in cases.items():
            for kind in ("fixed", "auto"):
                if kind == "fixed":
                    row = run_case(y, fs, i, order, dec, band, 70, tr)
                else:
                    row = auto_case(y, fs, (0.3, 40.0), tr)
                if "s" in row.get("pyoma2", {}):
                    row["speedup_vs_pyoma2"] = row["pyoma2"]["s"] / row["ballast"]["s"]
                report[f"{name} {kind}"] = row
    if args.json:
        print(json.dumps(report, default=float))
        return
    for name, row in report.items():
        print(f"== {name}: {dict((k, v) for k, v in row['settings'].items() if k != 'choices')}")
        for tool in ("ballast", "ballast_fixed_at_auto_settings", "pyoma2", "koma"):
            if tool not in row:
                continue
            r = row[tool]
            if "error" in r:
                print(f"  {tool:<8} failed: {r['error']}")
                continue
            desc = "; ".join(
                "-"
                if m is None
                else f"{m['f_Hz']:.4f} Hz ({100 * m['f_err']:+.2f} %) "
                f"z {100 * m['zeta']:.2f} %"
                + (f" MAC {m['mac']:.3f}" if m["mac"] is not None else "")
                for m in r["modes"]
            )
            print(f"  {tool[:14]:<14} {r['s']:7.2f} s  {r['peak_MiB']:7.1f} MiB  {desc}")
        if "speedup_vs_pyoma2" in row:
            print(f"  speedup vs pyOMA2: {row['speedup_vs_pyoma2']:.1f}x")


if __name__ == "__main__":
    main()
