"""Test support: modes of a beam on elastic or restrained supports from a Hermite finite-element
eigen-analysis of its own (independent of the simulator's finite differences), and a small
ambient campaign over given modes in the real miniSEED format."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.linalg

from pipeline.synth.ambient import GivenShapeMode, Mode, chain_records
from pipeline.synth.formats import write_miniseed

SPAN, MASS, EI = 19.85, 28015.0, 1.3068e11
START_NS = 1_620_802_800_000_000_000
SENSITIVITY = 4.0e5
OFFSET_S = 0.0015


def hermite_modes(
    k_N_m: float | None = None,
    k_theta_Nm_rad: float = 0.0,
    *,
    span_m: float = SPAN,
    mass_kg_m: float = MASS,
    EI_Nm2: float = EI,
    n_el: int = 120,
    n_modes: int = 2,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frequencies (Hz), node positions (m) and deflection shapes (rows, largest |w| 1) of a
    uniform Euler-Bernoulli beam on vertical springs ``k_N_m`` at both ends (None: pinned) with
    rotational springs ``k_theta_Nm_rad``; cubic Hermite elements, consistent mass."""
    le = span_m / n_el
    ke = (
        EI_Nm2
        / le**3
        * np.array(
            [
                [12, 6 * le, -12, 6 * le],
                [6 * le, 4 * le**2, -6 * le, 2 * le**2],
                [-12, -6 * le, 12, -6 * le],
                [6 * le, 2 * le**2, -6 * le, 4 * le**2],
            ]
        )
    )
    me = (
        mass_kg_m
        * le
        / 420
        * np.array(
            [
                [156, 22 * le, 54, -13 * le],
                [22 * le, 4 * le**2, 13 * le, -3 * le**2],
                [54, 13 * le, 156, -22 * le],
                [-13 * le, -3 * le**2, -22 * le, 4 * le**2],
            ]
        )
    )
    n = 2 * (n_el + 1)
    k, m = np.zeros((n, n)), np.zeros((n, n))
    for e in range(n_el):
        d = slice(2 * e, 2 * e + 4)
        k[d, d] += ke
        m[d, d] += me
    w_end = [0, n - 2]
    for dof in (1, n - 1):
        k[dof, dof] += k_theta_Nm_rad
    if k_N_m is None:
        keep = np.setdiff1d(np.arange(n), w_end)
    else:
        keep = np.arange(n)
        for dof in w_end:
            k[dof, dof] += k_N_m
    lam, vec = scipy.linalg.eigh(k[np.ix_(keep, keep)], m[np.ix_(keep, keep)])
    full = np.zeros((n, len(lam)))
    full[keep] = vec
    w = full[0::2, :n_modes].T
    w /= np.abs(w).max(axis=1, keepdims=True) * np.sign(w[:, n_el // 4 : n_el // 4 + 1])
    return np.sqrt(lam[:n_modes]) / (2 * np.pi), np.linspace(0, span_m, n_el + 1), w


def sensors(span_m: float = SPAN) -> list[dict]:
    """Two rows of seven vertical accelerometers at ``k L / 6`` (the supports included), one
    chain per row, as in the synthetic campaigns."""
    return [
        {
            "id": f"A{c}{k + 1}",
            "nslc": f"XX.BRC{c}.{k + 1:02d}.HNZ",
            "x_m": round(span_m * k / 6, 4),
            "y_m": y,
            "chain": c - 1,
        }
        for c, y in ((1, -2.0), (2, 2.0))
        for k in range(7)
    ]


def write_ambient_campaign(
    folder: Path,
    campaign_id: str,
    bending: tuple[np.ndarray, np.ndarray, np.ndarray],
    *,
    minutes: float = 10.0,
    seed: int = 0,
    zeta: float = 0.012,
) -> Path:
    """A campaign folder with only an ambient record over the given bending modes
    (``hermite_modes``' output) and two sine torsion modes at 9 and 21 Hz."""
    f, x_nodes, w = bending
    modes = [
        GivenShapeMode("bending", n + 1, float(fn), zeta, tuple(x_nodes), tuple(w[n]))
        for n, fn in enumerate(f)
    ] + [Mode("torsion", 1, 9.0, 1.25 * zeta), Mode("torsion", 2, 21.0, 1.25 * zeta)]
    s = sensors()
    rng = np.random.default_rng(seed)
    acc = chain_records(
        modes,
        np.array([a["x_m"] for a in s]),
        np.array([a["y_m"] for a in s]),
        SPAN,
        fs_hz=200.0,
        n=round(minutes * 60 * 200),
        offset_s=OFFSET_S,
        chain_of=np.array([a["chain"] for a in s]),
        noise_ms2=2e-5,
        rng=rng,
    )
    counts = np.rint(acc * SENSITIVITY).astype(np.int32)
    (folder / "accel").mkdir(parents=True)
    for c in (0, 1):
        t0 = START_NS + (round(OFFSET_S * 1e9) if c else 0)
        traces = [(a["nslc"], t0, 200.0, counts[i]) for i, a in enumerate(s) if a["chain"] == c]
        write_miniseed(folder / "accel" / f"BRC{c + 1}.mseed", traces)
    lines = [
        "[campaign]",
        f'id = "{campaign_id}"',
        'structure = "synthetic"',
        'timezone = "Europe/Rome"',
        "",
        "[bridge]",
        f"span_m = {SPAN}",
        f"mass_per_length_kg_m = {MASS}",
        "",
    ]
    for a in s:
        lines += [
            "[[accelerometers]]",
            f'id = "{a["id"]}"',
            f'nslc = "{a["nslc"]}"',
            f"x_m = {a['x_m']}",
            f"y_m = {a['y_m']}",
            'direction = "z"',
            f"sensitivity_counts_per_ms2 = {SENSITIVITY}",
            "",
        ]
    (folder / "campaign.toml").write_text("\n".join(lines))
    return folder
