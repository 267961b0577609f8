"""The embedded campaign of ``ballast demo``: a 19.85 m span, twenty minutes of ambient record
and three passages, two of them of a train of known weight and one of a freight train whose
weights are unknown, with hidden effects the loop has to find.

| passage | train | format | speed (manifest) | hidden |
|---|---|---|---|---|
| P1 | regional-2L7C | C-Box | 110 km/h | bridge_damping 2 % |
| P2 | freight-unknown | sensorTOOL csv | 90 km/h | bridge_damping 2 %, loads 8 % above nominal |
| P3 | regional-2L7C | C-Box | 120 km/h | bridge_damping 2 %, a laser drift of 2.5 um/s |

A true speed off the manifest's (``speed_error``) is not hidden here: from the bare base model
together with the missing damping, the base calibration settles where neither effect alone
halves the excess error, and the loop ends in ``unexplained`` (measured with 2 % and 3 %).

The freight train's loads are not a missing effect: a train with ``weights_known = false`` gets
``load_scale`` in its base model, so the base fits them.
"""

from __future__ import annotations

from collections.abc import Sequence

from pipeline.synth.campaign import TRAIN_TABLES, PassageSpec, SynthSpec

DEMO_CAMPAIGN = "demo-span"
DAMPING = ("bridge_damping", {"zeta": 0.02})

DEMO_PASSAGES = (
    PassageSpec("P1", 110.0, effects=(DAMPING,)),
    PassageSpec(
        "P2",
        90.0,
        train="freight-unknown",
        fmt="csv",
        effects=(DAMPING, ("load_scale", {"scale": 1.08})),
    ),
    PassageSpec("P3", 120.0, effects=(DAMPING, ("sensor_drift", {"drift_m_s": 2.5e-6}))),
)

#: The base model every passage starts from: EI from beam updating, refined by the fit (the
#: identified f1 carries an uncertainty of about 0.1 %, which moves the peak by more than the
#: laser noise), the entry time fitted, nothing else.
BASE_MODEL_TOML = 'name = "base"\n[base]\nEI_Nm2 = { fit = true }\n'


def hidden_effects(p: PassageSpec) -> list[str]:
    """The library effects a passage hides beyond its base model (``speed_error`` for a true
    speed off the manifest's; ``load_scale`` is in the base of an unknown-weight train)."""
    in_base = set() if TRAIN_TABLES[p.train]["weights_known"] else {"load_scale"}
    names = [name for name, _ in p.effects if name not in in_base]
    if p.true_speed_factor != 1.0:
        names.append("speed_error")
    return names


def demo_spec(*, ambient_minutes: float = 20.0, passages: Sequence[str] | None = None) -> SynthSpec:
    """The demo campaign's spec, optionally with a shorter ambient record or fewer passages."""
    chosen = tuple(p for p in DEMO_PASSAGES if passages is None or p.id in passages)
    unknown = set(passages or ()) - {p.id for p in DEMO_PASSAGES}
    if unknown:
        raise ValueError(
            f"the demo has no passage {sorted(unknown)[0]!r}; passages: "
            f"{[p.id for p in DEMO_PASSAGES]}"
        )
    return SynthSpec(campaign_id=DEMO_CAMPAIGN, ambient_minutes=ambient_minutes, passages=chosen)
