"""The built-in effect library (docs/design.md, adding an effect).

Each class states its signature: what it does to a midspan deflection record, and where.
``vehicle_suspension`` and ``train_mass`` make the system time-varying: the model then runs
the time-stepping path of :mod:`pipeline.physics.moving_mass`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from pipeline.physics.assembly import StructureSpec
from pipeline.physics.effects.base import Effect, LoadCase, Param, register


def builtin(cls: type[Effect]) -> type[Effect]:
    """Register a library effect (marked :attr:`Effect.builtin`)."""
    cls.builtin = True
    return register(cls)


@builtin
@dataclass(frozen=True)
class BridgeDamping(Effect):
    """Rayleigh damping of the bridge with equal ratio at bending modes 1 and 3."""

    name = "bridge_damping"
    category = "structure"
    params = (Param("zeta", "1", 0.02, (0.0, 1.0), 0.0, "damping ratio at bending modes 1 and 3"),)
    summary = "Rayleigh damping of the bridge, ratio zeta at bending modes 1 and 3"
    signature = (
        "lowers the resonant build-up during transit and makes the free vibration after the "
        "train decay; the quasi-static part is unchanged (window: after, band: first_mode)"
    )

    def structure(self, spec: StructureSpec, p: Mapping[str, float]) -> StructureSpec:
        return spec.with_(bridge_zeta=p["zeta"])


@builtin
@dataclass(frozen=True)
class BallastCoupling(Effect):
    """The track as a second beam on a distributed Kelvin-Voigt ballast layer (the TTBI)."""

    name = "ballast_coupling"
    category = "structure"
    params = (
        Param(
            "kf_Pa",
            "Pa",
            490.49e6,
            (6e6, 600e6),
            math.inf,
            "layer stiffness per length (N/m per m); neutral: rigid",
        ),
        Param(
            "cf_Pas",
            "Pa s",
            14.50e6,
            (1e5, 100e6),
            math.inf,
            "layer damping per length (N s/m per m); neutral: rigid",
        ),
    )
    summary = "track beam on a visco-elastic ballast layer; neutral: rigid layer"
    signature = (
        "spreads each axle over about 1 m of track and filters its high-frequency content; "
        "with a light rail the bridge's first mode gains almost no damping (band: higher)"
    )
    requires = ("track",)

    def structure(self, spec: StructureSpec, p: Mapping[str, float]) -> StructureSpec:
        return spec.with_(layer_kf_Pa=p["kf_Pa"], layer_cf_Pas=p["cf_Pas"])


@builtin
@dataclass(frozen=True)
class ElasticBearings(Effect):
    """Vertical springs of compliance 1/k at both supports."""

    name = "elastic_bearings"
    category = "structure"
    params = (
        Param("compliance_m_N", "m/N", 2e-10, (0.0, 5e-9), 0.0, "vertical compliance per support"),
    )
    summary = "vertical bearing springs (compliance 1/k) at both supports"
    signature = (
        "adds a settlement proportional to the load on the span (deeper quasi-static trough "
        "while vehicles are on the span, most at entry and exit) and lowers f1 "
        "(windows: transit_k, band: quasi_static)"
    )

    #: the time-stepping path needs a structure that decouples in the sine basis
    conflicts = ("train_mass", "vehicle_suspension")

    def structure(self, spec: StructureSpec, p: Mapping[str, float]) -> StructureSpec:
        return spec.with_(bearing_compliance_m_N=p["compliance_m_N"])


@builtin
@dataclass(frozen=True)
class HeldTrack(Effect):
    """The track runs on over the deck's ends onto the embankment and is held there
    (docs/physics.md, "The track held at the abutments").

    The rail is then its own beam, on the deck's layer (``ballast_coupling``'s values, or the
    paper's with a rigid layer) and on the embankment (``embankment_Pa``, ``embankment_Pas``)
    over each approach, continuous over the deck's ends: a force near an end is partly carried
    into the embankment (3.3 um per 200 kN axle at midspan on the paper's bridge and rail, on
    rigid supports), and with ``elastic_bearings`` a force reaches a bearing as the held track
    passes it (about half of it at the end itself), and the track resists and damps the end's
    settlement.  Without it the rail rests on the deck's ends and a force arrives on a bearing
    over the approach ramp (:data:`pipeline.physics.trains.APPROACH_M`).
    """

    name = "held_track"
    category = "structure"
    params = (
        Param(
            "embankment_Pa",
            "Pa",
            1.0e8,
            (2e7, 2e9),
            # neutral (inf): the track is not held; the effect is in or out (one direction in
            # the score test), as ballast_coupling's rigid layer
            math.inf,
            "the track's foundation modulus on the approaches (N/m per m)",
        ),
        Param(
            "embankment_Pas",
            "Pa s",
            2.0e5,
            (0.0, 1e8),
            math.inf,
            "the track's foundation damping on the approaches (N s/m per m)",
        ),
    )
    summary = (
        "the rail continuous over the deck's ends onto the embankment, held there (absent: the "
        "rail rests on the deck's ends)"
    )
    signature = (
        "each axle's load enters and leaves the deck through the held track: the entry and exit "
        "of every axle, the free vibration's amplitude, and with elastic bearings the timing "
        "of their settlement (windows: transit_k, after; band: first_mode, quasi_static)"
    )
    requires = ("track",)

    #: the time-stepping path needs a structure that decouples in the sine basis
    conflicts = ("train_mass", "vehicle_suspension")

    def structure(self, spec: StructureSpec, p: Mapping[str, float]) -> StructureSpec:
        if not (math.isfinite(p["embankment_Pa"]) and math.isfinite(p["embankment_Pas"])):
            return spec  # the neutral values: the track is not held
        return spec.with_(
            track_held=True,
            embankment_Pa=p["embankment_Pa"],
            embankment_Pas=p["embankment_Pas"],
        )


@builtin
@dataclass(frozen=True)
class RotationalRestraint(Effect):
    """Partial fixity: a rotational spring at each support."""

    name = "rotational_restraint"
    category = "structure"
    params = (
        Param(
            "k_theta_Nm_rad", "N m/rad", 1e9, (0.0, 1e11), 0.0, "rotational stiffness per support"
        ),
    )
    summary = "rotational springs at the supports (partial fixity; neutral 0: pinned)"
    signature = (
        "a shallower midspan trough and a higher f1; hogging near the supports "
        "(windows: transit_k, band: quasi_static)"
    )

    #: the time-stepping path needs a structure that decouples in the sine basis
    conflicts = ("train_mass", "vehicle_suspension")

    def structure(self, spec: StructureSpec, p: Mapping[str, float]) -> StructureSpec:
        return spec.with_(k_theta_Nm_rad=p["k_theta_Nm_rad"])


@builtin
@dataclass(frozen=True)
class AxleLoads(Effect):
    """The manifest's axles instead of the lumped junction forces."""

    name = "axle_loads"
    category = "load"
    summary = "the manifest's axle geometry instead of one force per vehicle junction"
    signature = (
        "splits each junction peak into bogie and axle sub-peaks and changes the excitation "
        "harmonics (windows: transit_k, bands: quasi_static and higher)"
    )

    def loads(self, case: LoadCase, p: Mapping[str, float]) -> LoadCase:
        # the axles carry what the case's forces carry in total (a load scale before is kept)
        axles = case.train.axles()
        return case.with_(forces=axles.scaled(case.forces.total_N / axles.total_N))


@builtin
@dataclass(frozen=True)
class LoadDispersion(Effect):
    """Each force spread uniformly along the deck by rail, sleepers and ballast."""

    name = "load_dispersion"
    category = "load"
    params = (Param("spread_m", "m", 1.0, (0.0, 5.0), 0.0, "width of the spread"),)
    summary = "each axle load spread uniformly over a length of deck"
    signature = "rounds the peaks as loads enter and leave (windows: transit_k, band: higher)"
    #: the time-stepping path loads points
    conflicts = ("train_mass", "vehicle_suspension")

    def loads(self, case: LoadCase, p: Mapping[str, float]) -> LoadCase:
        return case.with_(spread_m=p["spread_m"])


@builtin
@dataclass(frozen=True)
class LoadScale(Effect):
    """The train's weight differs from the manifest's by a factor."""

    name = "load_scale"
    category = "load"
    params = (Param("scale", "1", 1.0, (0.3, 2.0), 1.0, "factor on every load"),)
    summary = "the train's weight differs from the manifest's (neutral 1)"
    signature = "scales the whole response; the shape is unchanged (every window and band)"

    def loads(self, case: LoadCase, p: Mapping[str, float]) -> LoadCase:
        return case.with_(forces=case.forces.scaled(p["scale"]))


@builtin
@dataclass(frozen=True)
class SpeedError(Effect):
    """The true speed differs from the manifest's by a factor."""

    name = "speed_error"
    category = "measurement"
    params = (
        Param(
            "speed_factor",
            "1",
            1.0,
            (0.8, 1.2),
            1.0,
            "true / manifest speed",
            # a 1.6 % error moves the tail of a 200 m train by a first-mode period
            profile_step=0.005,
        ),
    )
    summary = "the true speed differs from the manifest's (neutral 1)"
    signature = (
        "stretches or compresses the record in time, so the error grows along the train "
        "(the last transit windows most) and the resonant part changes"
    )

    def loads(self, case: LoadCase, p: Mapping[str, float]) -> LoadCase:
        return case.with_(speed_m_s=case.speed_m_s * p["speed_factor"])


@builtin
@dataclass(frozen=True)
class SensorDrift(Effect):
    """A laser's linear drift, from the train's entry (the constant part is the base model's
    ``offset_m``)."""

    name = "sensor_drift"
    category = "measurement"
    params = (Param("drift_m_s", "m/s", 0.0, (-1e-4, 1e-4), 0.0, "drift rate"),)
    summary = "laser drift (w += drift t, t from the train's entry)"
    additive_output = True
    signature = (
        "a straight line through the record from the train's entry, visible in the before and "
        "after windows"
    )

    def output(self, t_s: np.ndarray, w_m: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
        return w_m + (p["drift_m_s"] * t_s)[None, :]


@builtin
@dataclass(frozen=True)
class TrainMass(Effect):
    """The axles' mass moving with them: the train's inertia on the deck."""

    name = "train_mass"
    category = "load"
    params = (
        Param(
            "mass_fraction",
            "1",
            0.3,
            (0.0, 1.0),
            0.0,
            "mass moving with each contact point, as a fraction of its load / g",
        ),
    )
    summary = "the axles' mass moving with them (lowers f1 while the train is on the span)"
    signature = (
        "lowers the first-mode frequency while the train is on the span: the oscillation "
        "during the transit windows drifts out of phase, the after window is unchanged "
        "(band: first_mode)"
    )
    time_varying = True

    def loads(self, case: LoadCase, p: Mapping[str, float]) -> LoadCase:
        return case.with_(riders=replace(case.riders, mass_fraction=p["mass_fraction"]))


@builtin
@dataclass(frozen=True)
class VehicleSuspension(Effect):
    """Sprung car bodies on the moving axles (a quarter-car per load point)."""

    name = "vehicle_suspension"
    category = "load"
    params = (
        Param("body_freq_Hz", "Hz", 1.5, (0.5, 6.0), 1.5, "body frequency on its suspension"),
        Param("body_zeta", "1", 0.2, (0.02, 0.6), 0.2, "damping ratio of the suspension"),
        Param(
            "sprung_fraction",
            "1",
            0.7,
            (0.0, 1.0),
            0.0,
            "sprung body mass, as a fraction of each load / g",
        ),
    )
    summary = "sprung car bodies on the moving axles (neutral: sprung_fraction 0)"
    signature = (
        "the bodies absorb part of the bridge's first-mode oscillation while they are on it "
        "and bounce at their own frequency: the transit windows' dynamic part shrinks and "
        "shifts (band: first_mode, some quasi_static)"
    )
    time_varying = True

    def loads(self, case: LoadCase, p: Mapping[str, float]) -> LoadCase:
        riders = replace(
            case.riders,
            sprung_fraction=p["sprung_fraction"],
            body_freq_Hz=p["body_freq_Hz"],
            body_zeta=p["body_zeta"],
        )
        return case.with_(riders=riders)
