"""One writer per campaign: a lease held in a small Delta table of the store.

Two ingests of one campaign must not interleave: each stages its samples beside the previous
ingest's and prunes the others' after its ``runs`` row commits, so a second writer's staged
rows would be pruned by the first (the latest ``runs`` row then has no samples), and two blind
appends of the same inputs would both land (every sample twice). :class:`CampaignLease`
serialises them.

The lease is the table properties of ``<store>/_locks/<campaign>`` (a Delta table with no
rows): taking it is a metadata commit (``ballast.lease.*`` = holder token, pid, host, times),
and Delta refuses a metadata commit when another one landed since the version it read
(``Metadata changed since last commit``). So of two writers that both saw the lease free,
exactly one commits; the other sees it held and waits. The same commit protocol runs on a
folder (atomic rename) and on S3 or MinIO (``conditional_put = etag``), so one mechanism
serves both stores.

A lease is stale, and may be taken over, when its ``expires`` time has passed (the holder
renews it at every step of its write) or when its holder ran on this host and its process is
gone (a writer killed with ``kill -9`` frees its campaign at once on the same machine, after
the lease time elsewhere).

Every take, renewal and release is one commit of the lock table, so its log would grow by two
commits per lease for ever, and every load of the table (each wait poll, each renewal) would
replay all of them: two edits ingested side by side got slower round after round. The lease's
commits therefore also set the table's ``delta.checkpointInterval`` (:data:`CHECKPOINT_EVERY`)
and a short ``delta.logRetentionDuration`` (:data:`LOG_RETENTION`): Delta writes a checkpoint
every few commits and then deletes the commit files older than the retention, so a load reads
one checkpoint and at most :data:`CHECKPOINT_EVERY` commits however many leases came before
(an existing lock table is converted by its next lease).
"""

from __future__ import annotations

import os
import random
import socket
import time
import uuid
from dataclasses import dataclass

import pyarrow as pa
from deltalake import DeltaTable
from deltalake.exceptions import CommitFailedError, DeltaError, TableNotFoundError

PREFIX = "ballast.lease."
#: seconds a lease lasts without renewal (``$BALLAST_LEASE_S``)
LEASE_S = float(os.environ.get("BALLAST_LEASE_S", "900"))
#: seconds a writer waits for a held lease before giving up (``$BALLAST_LOCK_WAIT_S``)
WAIT_S = float(os.environ.get("BALLAST_LOCK_WAIT_S", "600"))
_EMPTY = pa.schema([("lease", pa.string())])
#: a checkpoint of the lock table every this many commits (a load replays at most as many)
CHECKPOINT_EVERY = 10
#: how long the lock table keeps commit files that a newer checkpoint summarises (its history
#: is of no use; the minute only spares a reader that found the older checkpoint just before)
LOG_RETENTION = "interval 1 minute"
#: the table properties that keep the lock table's log short (set by every lease commit)
LOG_PROPS = {
    "delta.checkpointInterval": str(CHECKPOINT_EVERY),
    "delta.logRetentionDuration": LOG_RETENTION,
}
#: loads of the lock table tried before an error is raised (a checkpoint deleted under us)
LOAD_ATTEMPTS = 5


class CampaignBusy(RuntimeError):
    """Another writer holds the campaign's lease (and kept it longer than we waited)."""


class LeaseLost(RuntimeError):
    """Our lease expired and another writer took the campaign over before we committed."""


@dataclass(frozen=True)
class Holder:
    """Who holds a lease, as its table properties say."""

    token: str
    pid: int
    host: str
    what: str
    since: float
    expires: float

    @classmethod
    def parse(cls, conf: dict[str, str]) -> Holder | None:
        """The holder in a lock table's configuration, None when the lease is free."""
        token = conf.get(PREFIX + "token", "")
        if not token:
            return None
        return cls(
            token,
            int(conf.get(PREFIX + "pid", "0") or 0),
            conf.get(PREFIX + "host", ""),
            conf.get(PREFIX + "what", ""),
            float(conf.get(PREFIX + "since", "0") or 0),
            float(conf.get(PREFIX + "expires", "0") or 0),
        )

    def stale(self, now: float) -> bool:
        """Expired, or held by a process of this host that no longer runs."""
        if now > self.expires:
            return True
        return self.host == socket.gethostname() and not _alive(self.pid)

    def describe(self) -> str:
        """``'ingest by pid 123 on host h since 02:51:07 UTC'``."""
        since = time.strftime("%H:%M:%S UTC", time.gmtime(self.since))
        return f"{self.what} by pid {self.pid} on host {self.host} since {since}"


def _alive(pid: int) -> bool:
    """Whether a process of this host runs (a zombie counts as gone)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[-1].split()[0] != "Z"
    except OSError:
        return True


def _is_race(exc: Exception) -> bool:
    """A commit that lost to another writer's (Delta's optimistic concurrency)."""
    text = str(exc).lower()
    return isinstance(exc, CommitFailedError) or any(
        s in text for s in ("conflict", "concurrent", "already exists", "metadata changed")
    )


class CampaignLease:
    """The lease of one campaign's writes in a store (a context manager).

    Parameters
    ----------
    root_uri : str
        The store's root (a folder path or ``s3://bucket/prefix``).
    campaign : str
        The campaign id (``[A-Za-z0-9._-]``, so a safe path segment).
    what : str
        What the holder does (``ingest``), for the message a waiting writer prints.
    storage_options : dict, optional
        The store's object-store options.
    wait_s : float
        Seconds to wait for a held lease before :class:`CampaignBusy`.
    lease_s : float
        Seconds the lease lasts unless renewed.
    """

    def __init__(
        self,
        root_uri: str,
        campaign: str,
        what: str = "ingest",
        storage_options: dict[str, str] | None = None,
        wait_s: float = WAIT_S,
        lease_s: float = LEASE_S,
    ) -> None:
        self.uri = f"{str(root_uri).rstrip('/')}/_locks/{campaign}"
        self.campaign = campaign
        self.what = what
        self.storage_options = storage_options
        self.wait_s = wait_s
        self.lease_s = lease_s
        self.token = uuid.uuid4().hex
        self.waited_for: Holder | None = None
        self.waited_s = 0.0
        self._dt: DeltaTable | None = None

    def _load(self) -> DeltaTable:
        """The lock table's current version.

        A load that found a checkpoint which the retention then deleted (another lease's
        commit wrote a newer one meanwhile) fails; it is tried again.

        Raises
        ------
        TableNotFoundError
            The table does not exist yet.
        """
        for attempt in range(LOAD_ATTEMPTS):
            try:
                return DeltaTable(self.uri, storage_options=self.storage_options)
            except TableNotFoundError:
                raise
            except DeltaError:
                if attempt == LOAD_ATTEMPTS - 1:
                    raise
                time.sleep(random.uniform(0.01, 0.05))
        raise AssertionError("unreachable")

    def _table(self) -> DeltaTable:
        """The lock table at its latest version, created (empty, free) on first use.

        Loaded once; later calls (each wait poll, each renewal) read only the commits since
        (``update_incremental``: a listing and the new commit files), not the table again.
        """
        if self._dt is not None:
            try:
                self._dt.update_incremental()
                return self._dt
            except DeltaError:
                self._dt = None
        self._dt = self._open()
        return self._dt

    def _open(self) -> DeltaTable:
        """The lock table loaded from its latest checkpoint, created first if need be."""
        try:
            return self._load()
        except TableNotFoundError:
            pass
        if "://" not in self.uri:
            os.makedirs(os.path.dirname(self.uri), exist_ok=True)
        try:
            DeltaTable.create(
                self.uri,
                _EMPTY,
                mode="ignore",
                configuration=LOG_PROPS,
                storage_options=self.storage_options,
            )
        except DeltaError as exc:
            if not _is_race(exc):
                raise
        return self._load()

    def _props(self, now: float) -> dict[str, str]:
        """The lease's table properties, held by us from ``now`` (and the log's own)."""
        return {
            **LOG_PROPS,
            PREFIX + "token": self.token,
            PREFIX + "pid": str(os.getpid()),
            PREFIX + "host": socket.gethostname(),
            PREFIX + "what": self.what,
            PREFIX + "since": repr(now),
            PREFIX + "expires": repr(now + self.lease_s),
        }

    def _try_take(self) -> Holder | None:
        """Take the lease if free or stale; returns the other holder when it is not ours."""
        dt = self._table()
        holder = Holder.parse(dt.metadata().configuration)
        now = time.time()
        if holder is not None and holder.token != self.token and not holder.stale(now):
            return holder
        try:
            dt.alter.set_table_properties(self._props(now), raise_if_not_exists=False)
        except (CommitFailedError, DeltaError) as exc:
            if not _is_race(exc):
                raise
            return Holder.parse(self._table().metadata().configuration) or holder
        return None

    def acquire(self) -> CampaignLease:
        """Wait for the lease and take it.

        Raises
        ------
        CampaignBusy
            Another writer held it for longer than ``wait_s`` seconds.
        """
        start = time.monotonic()
        while True:
            other = self._try_take()
            if other is None:
                self.waited_s = time.monotonic() - start
                return self
            self.waited_for = other
            if time.monotonic() - start > self.wait_s:
                raise CampaignBusy(
                    f"campaign {self.campaign!r} is being written by another writer "
                    f"({other.describe()}; lease {self.uri}); waited {self.wait_s:.0f} s. "
                    "Try again when it has finished (the store is unchanged by this run)"
                )
            time.sleep(random.uniform(0.05, 0.25))

    def renew(self) -> None:
        """Extend our lease (call between the steps of a write, before each commit).

        Raises
        ------
        LeaseLost
            Another writer took the lease over (ours had expired): commit nothing more.
        """
        dt = self._table()
        holder = Holder.parse(dt.metadata().configuration)
        if holder is None or holder.token != self.token:
            raise LeaseLost(self._lost_message(holder))
        if time.time() < holder.since + self.lease_s / 4 and holder.expires > time.time():
            return
        try:
            dt.alter.set_table_properties(self._props(time.time()), raise_if_not_exists=False)
        except (CommitFailedError, DeltaError) as exc:
            if not _is_race(exc):
                raise
            raise LeaseLost(self._lost_message(None)) from None

    def _lost_message(self, holder: Holder | None) -> str:
        who = f" ({holder.describe()})" if holder else ""
        return (
            f"campaign {self.campaign!r}: another writer won{who}: this run's lease on "
            f"{self.uri} ran out before it committed; it committed nothing more. Re-run it"
        )

    def release(self) -> None:
        """Free the lease if it is still ours (a lost race means someone else holds it)."""
        for _ in range(5):
            dt = self._table()
            holder = Holder.parse(dt.metadata().configuration)
            if holder is None or holder.token != self.token:
                return
            free = {**LOG_PROPS, **{k: "" for k in self._props(0.0) if k.startswith(PREFIX)}}
            try:
                dt.alter.set_table_properties(free, raise_if_not_exists=False)
                return
            except (CommitFailedError, DeltaError) as exc:
                if not _is_race(exc):
                    raise
                time.sleep(random.uniform(0.01, 0.05))

    def __enter__(self) -> CampaignLease:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
