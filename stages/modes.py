"""The identification stage: SSI-COV modes from a campaign's ambient records (``ballast oma``,
the ``identify-modes`` flow)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from pipeline.oma.identify import identify_modes
from pipeline.oma.ssi import OMAError
from stages.errors import StageInputError
from storage.delta import Store
from storage.raw import NotInStore
from storage.results import oma_input, write_modes


@dataclass(frozen=True)
class OmaSettings:
    """SSI-COV settings; the defaults are the paper's (the one place they are written).

    Parameters
    ----------
    i : int
        Toeplitz block rows.
    max_order : int
        Largest model order.
    n_blocks : int
        Blocks for the uncertainty.
    decimate : int or None
        Decimation factor (None: to at most 100 Hz).
    """

    i: int = 7
    max_order: int = 20
    n_blocks: int = 70
    decimate: int | None = None

    def as_dict(self) -> dict:
        """The settings by name (part of the stage's cache key)."""
        return asdict(self)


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

    def as_json(self) -> dict:
        """The ``ballast oma --json`` object."""
        return {
            "campaign": self.campaign,
            "modes": self.modes,
            "settings": self.settings,
            "mac_matrix": self.mac_matrix,
            "chain_delays_s": self.chain_delays_s,
            "figure": self.figure,
        }


def identify(
    store: Store,
    campaign: str,
    settings: OmaSettings = OmaSettings(),
    *,
    run_id: str | None = None,
) -> OmaResult:
    """Identify modes from the campaign's vertical accelerometers; write ``poles``, ``modes``
    and the stabilization figure (``<files>/figures/<campaign>/stabilization.png``).

    Raises
    ------
    StageInputError
        The campaign is not in the store, or its records cannot be identified.
    """
    try:
        data = oma_input(store, campaign)
        result = identify_modes(
            data.y, data.fs, data.ids, data.y_m, data.delays_s, **settings.as_dict()
        )
    except (NotInStore, OMAError, ValueError) as exc:
        raise StageInputError(str(exc)) from None
    input_hash, modes = write_modes(store, campaign, result, data.ingest_hash, run_id)
    from pipeline.report.figures import plot_stabilization

    fig = plot_stabilization(
        result, data.y, data.fs, figure_dir(store, campaign) / "stabilization.png"
    )
    return OmaResult(
        campaign=campaign,
        input_hash=input_hash,
        modes=modes,
        settings=result.settings,
        mac_matrix=result.mac_matrix(),
        chain_delays_s={a.id: float(d) for a, d in zip(data.sensors, data.delays_s, strict=True)},
        figure=str(fig),
        fs_Hz=data.fs,
    )


def figure_dir(store: Store, campaign: str) -> Path:
    """The campaign's figure folder under the store's files root (created)."""
    folder = Path(store.files_root) / "figures" / campaign
    folder.mkdir(parents=True, exist_ok=True)
    return folder
