"""The identification stage: SSI-COV modes from a campaign's ambient records (``ballast oma``,
the ``identify-modes`` flow)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from pipeline.oma.identify import identify_modes
from pipeline.oma.ssi import OMAError
from stages.errors import StageInputError
from storage.delta import Store
from storage.files import figure_folder, figure_path, writable_figure_folder
from storage.raw import NotInStore
from storage.results import oma_input, write_modes

#: Named settings (``ballast oma --preset``); "auto" chooses every setting from the record
#: (pipeline/oma/auto.py), "paper" is the paper's SSI-COV: i = 7, orders up to 20, n_b = 70,
#: the record decimated to at most 100 Hz.
PRESETS: dict[str, dict[str, float]] = {
    "auto": {},
    "paper": {"i": 7, "max_order": 20, "n_blocks": 70, "max_rate_Hz": 100.0},
}


@dataclass(frozen=True)
class OmaSettings:
    """SSI-COV settings (the one place their defaults are written): None is chosen from the
    record, or taken from the preset; a value given wins over both.

    Parameters
    ----------
    i : int or None
        Toeplitz block rows (None: lags covering four periods of the lowest frequency of
        interest).
    max_order : int or None
        Largest model order (None: grown until the modes stop changing).
    n_blocks : int or None
        Blocks for the uncertainty (None: from the record's length, 20 to 70).
    decimate : int or None
        Decimation factor (None: from the highest frequency of interest).
    preset : str
        A name of :data:`PRESETS`.
    f_min_Hz, f_max_Hz : float or None
        The frequency range of interest (Hz); None: the spectrum's peaks.
    """

    i: int | None = None
    max_order: int | None = None
    n_blocks: int | None = None
    decimate: int | None = None
    preset: str = "auto"
    f_min_Hz: float | None = None
    f_max_Hz: float | None = None

    def as_dict(self) -> dict:
        """The settings by name (part of the stage's cache key)."""
        return asdict(self)

    def resolved(self) -> dict:
        """Keyword arguments of :func:`pipeline.oma.identify.identify_modes`: the given
        values, else the preset's, each with its source.

        Raises
        ------
        StageInputError
            The preset is unknown, or only one end of the frequency range is given.
        """
        if self.preset not in PRESETS:
            raise StageInputError(
                f"unknown preset {self.preset!r} (the presets are {sorted(PRESETS)})"
            )
        if (self.f_min_Hz is None) != (self.f_max_Hz is None):
            raise StageInputError("give both ends of the frequency range (--f-min and --f-max)")
        preset = PRESETS[self.preset]
        out: dict = {"preset": self.preset, "sources": {}}
        for key in ("i", "max_order", "n_blocks", "decimate"):
            value = getattr(self, key)
            if value is not None:
                out[key], out["sources"][key] = value, "given"
            elif key in preset:
                out[key], out["sources"][key] = int(preset[key]), "preset"
        if self.decimate is None and "max_rate_Hz" in preset:
            out["max_rate_Hz"] = preset["max_rate_Hz"]
        if self.f_min_Hz is not None:
            out["f_range_Hz"] = (self.f_min_Hz, self.f_max_Hz)
        return out


@dataclass
class OmaResult:
    """An identification as written: its input hash, the modes, and what to show of it."""

    campaign: str
    input_hash: str
    modes: list[dict]
    settings: dict
    mac_matrix: list
    chain_delays_s: dict[str, float]
    figure: str
    fs_Hz: float
    findings: list[dict]

    def as_json(self) -> dict:
        """The ``ballast oma --json`` object."""
        return {
            "campaign": self.campaign,
            "modes": self.modes,
            "settings": self.settings,
            "mac_matrix": self.mac_matrix,
            "chain_delays_s": self.chain_delays_s,
            "figure": self.figure,
            "findings": self.findings,
        }


def identify(
    store: Store,
    campaign: str,
    settings: OmaSettings = OmaSettings(),
    *,
    run_id: str | None = None,
) -> OmaResult:
    """Identify modes from the campaign's vertical accelerometers; write ``poles``, ``modes``
    and the stabilization figure (``<files>/figures/<campaign>/stabilization.png``). The
    settings used, each with its reason, are in the result's ``settings["choices"]``; without
    a mode, ``findings`` says what was tried and what to try.

    Raises
    ------
    StageInputError
        The campaign is not in the store, or its records cannot be identified.
    """
    try:
        kwargs = settings.resolved()
        data = oma_input(store, campaign)
        figure_dir(store, campaign)  # before any commit: the figure is written last
        result = identify_modes(data.y, data.fs, data.ids, data.y_m, data.delays_s, **kwargs)
    except (NotInStore, OMAError, ValueError) as exc:
        raise StageInputError(str(exc)) from None
    input_hash, modes = write_modes(store, campaign, result, data.ingest_hash, run_id)
    from pipeline.report.figures import plot_stabilization

    fig = plot_stabilization(result, data.y, data.fs, figure_path(store, campaign, "stabilization"))
    return OmaResult(
        campaign=campaign,
        input_hash=input_hash,
        modes=modes,
        settings=result.settings,
        mac_matrix=result.mac_matrix(),
        chain_delays_s={a.id: float(d) for a, d in zip(data.sensors, data.delays_s, strict=True)},
        figure=str(fig),
        fs_Hz=data.fs,
        findings=result.findings,
    )


def figure_dir(store: Store, campaign: str) -> Path:
    """The campaign's figure folder under the store's files root, made and checked writable
    (a file created and removed in it), so that a stage refuses before its first commit.

    Raises
    ------
    StageInputError
        The folder cannot be made or written to (read-only, full, a file in its place),
        naming it.
    """
    try:
        return writable_figure_folder(store, campaign)
    except OSError as exc:
        raise StageInputError(
            f"figure folder {figure_folder(store, campaign)}: "
            f"{(exc.strerror or str(exc)).lower()}; nothing was "
            "computed or written, the store keeps its last complete version (make the folder "
            "writable and re-run)"
        ) from None
