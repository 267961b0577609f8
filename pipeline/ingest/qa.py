"""QA across the streams of a campaign: rates against nominal and between chains, start
offsets between accelerometer chains (measured in samples, recorded, never snapped)."""

from __future__ import annotations

from collections import Counter, defaultdict

from pipeline.ingest.records import Finding, Stream

#: Relative rate deviation (from nominal) above which a stream is flagged.
RATE_TOLERANCE = 1e-6


def rate_findings(streams: list[Stream], kind: str) -> list[Finding]:
    """Streams of one kind whose rate differs from the most common (nominal) one."""
    group = [s for s in streams if s.kind == kind]
    if not group:
        return []
    nominal = Counter(s.fs_hz for s in group).most_common(1)[0][0]
    out = []
    for s in group:
        dev = (s.fs_hz - nominal) / nominal
        if abs(dev) > RATE_TOLERANCE:
            out.append(
                Finding(
                    s.stream_id,
                    "sample_rate",
                    s.fs_hz,
                    "Hz",
                    "error",
                    f"rate {s.fs_hz:g} Hz differs from the nominal {nominal:g} Hz by "
                    f"{dev * 1e6:+.0f} ppm (the other {kind} streams); kept at its own rate",
                )
            )
    return out


def chain_offsets(streams: list[Stream]) -> list[Finding]:
    """Start of each accelerometer chain (miniSEED station) against the first chain."""
    chains: dict[str, list[Stream]] = defaultdict(list)
    for s in streams:
        if s.kind == "accel" and s.stream_id.count(".") == 3:
            chains[s.stream_id.split(".")[1]].append(s)
    if len(chains) < 2:
        return []
    starts = {c: min(s.t0_ns for s in group) for c, group in chains.items()}
    ref = min(starts, key=lambda c: (starts[c], c))
    fs = chains[ref][0].fs_hz
    out = []
    for c, t0 in sorted(starts.items()):
        if c == ref:
            continue
        dt_ms = (t0 - starts[ref]) / 1e6
        samples = dt_ms / 1e3 * fs
        out.append(
            Finding(
                c,
                "chain_offset",
                dt_ms,
                "ms",
                "info",
                f"chain {c} starts {dt_ms:.3f} ms ({samples:.2f} samples) after chain {ref}; "
                "recorded, not snapped (corrected where mode shapes are formed)",
            )
        )
    for c, group in sorted(chains.items()):
        spread = (max(s.t0_ns for s in group) - min(s.t0_ns for s in group)) / 1e6
        if spread > 0:
            out.append(
                Finding(
                    c,
                    "start_within_chain",
                    spread,
                    "ms",
                    "warning",
                    f"streams of chain {c} start up to {spread:.3f} ms apart",
                )
            )
    return out
