"""Claims: which driver trains which run, so that drivers sharing one results folder (on one
machine, or on several over a shared filesystem) split a study instead of training it twice.

A claim is the file `<results>/.claims/<run_id>`, created exclusively (O_EXCL) by the driver that
will train the run and holding its owner (host, pid, a random id). While the run is in flight the
driver's heartbeat thread touches the file every TTL / 4 seconds; once the run is committed it is
done for good (below), so a second driver whose plan is older never trains it again. A
`running` claim expires when its heartbeat has stopped for TTL seconds, at once when its owner
is a process of this host that no longer exists (a driver killed with -9): the next driver takes
it over by renaming the stale file aside first (only one renamer wins), then creating its own.

A committed run's claim does not stay one file per run: the driver appends a line "run_id
when-done" to its batch file, `<results>/.claims/_done-<driver id>.log`, then removes the run's claim
file (the line first: a crash between leaves both, and a run a batch holds is done). A claim created
for a run a batch holds is given back at once (unless the run is retried on purpose). The lines are
not flushed to disk one by one: a power loss may forget a run's line, and then at worst a driver
whose plan is older trains it again (its results were flushed with its commit, and the store keeps
a run's latest row). Stores of older versions kept a file saying `done` per run: they read as done,
and `recipe sweep compact` folds them into a batch.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import threading
import time
import uuid
from pathlib import Path

TTL = 60.0  # seconds a running claim lives without its heartbeat


class Claims:
    def __init__(self, root: Path, ttl: float = TTL):
        self.dir = Path(root) / ".claims"
        self.ttl = ttl
        self.owner = {"host": socket.gethostname(), "pid": os.getpid(), "id": uuid.uuid4().hex[:12]}
        self._running: set[str] = set()
        self._folded: dict[str, float] = {}  # run_id -> when done, from the batch files read so far
        self._read_to: dict[str, int] = {}  # batch file -> bytes read (a batch only grows)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # --- what a claim file says
    def _read(self, path: Path) -> dict | None:
        try:
            return json.loads(path.read_text() or "{}")
        except (FileNotFoundError, json.JSONDecodeError):
            return None

    def _stale(self, path: Path, claim: dict) -> bool:
        if claim.get("state") == "done":
            return False
        if claim.get("host") == self.owner["host"] and claim.get("pid") and not _alive(int(claim["pid"])):
            return True
        try:
            return time.time() - path.stat().st_mtime > self.ttl
        except FileNotFoundError:
            return True

    def _create(self, path: Path) -> bool:
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
        except FileExistsError:
            return False
        with os.fdopen(fd, "w") as f:
            json.dump({**self.owner, "state": "running"}, f)
        return True

    # --- what a driver does
    def take(self, run_id: str, again: bool = False) -> bool:
        """Claim a run before training it; False if another live driver has it, or it is done
        (unless `again`: a failed run retried on purpose)."""
        self.dir.mkdir(parents=True, exist_ok=True)
        path = self.dir / run_id
        if not self._create(path):
            claim = self._read(path) or {}  # unreadable: being written by its driver, held until stale
            if not (self._stale(path, claim) or (again and claim.get("state") == "done")):
                return False
            try:  # take the stale claim over: only one driver's rename of it succeeds
                os.replace(path, self.dir / f".{run_id}.{self.owner['id']}.expired")
            except FileNotFoundError:
                return False
            (self.dir / f".{run_id}.{self.owner['id']}.expired").unlink(missing_ok=True)
            if not self._create(path):
                return False
        if not again and self.folded_at(run_id) is not None:  # done: a batch holds it (a stale claim: a crash after its line)
            path.unlink(missing_ok=True)
            return False
        with self._lock:
            self._running.add(run_id)
        return True

    def folded_at(self, run_id: str) -> float | None:
        """When a folded run was done (None where no batch holds it), reading what the batches gained since."""
        if run_id not in self._folded:
            for batch in self.dir.glob("_done-*.log"):
                with contextlib.suppress(FileNotFoundError), open(batch, "rb") as f:
                    f.seek(self._read_to.get(batch.name, 0))
                    lines = f.read().split(b"\n")
                    self._read_to[batch.name] = f.tell() - len(lines[-1])  # a line being appended: read it next time
                for line in lines[:-1]:
                    i, _, at = line.decode().partition(" ")
                    self._folded[i] = max(float(at), self._folded.get(i, 0.0))
        return self._folded.get(run_id)

    def fold(self) -> int:
        """Per-run `done` claim files (a store of an older version) appended to this driver's batch,
        then removed (each only while it still says done and is older than the TTL: a run retried
        since has a claim of its own); `recipe sweep compact` calls it."""
        at: dict[str, float] = {}
        for path in self.dir.iterdir() if self.dir.is_dir() else []:
            if path.name.startswith((".", "_")):
                continue
            claim = self._read(path)
            with contextlib.suppress(FileNotFoundError):
                if claim and claim.get("state") == "done" and time.time() - path.stat().st_mtime > self.ttl:
                    at[path.name] = path.stat().st_mtime
        if not at:
            return 0
        self._append(at, flush=True)
        for run_id in at:  # the batch first: a crash before the removals leaves both, each saying done
            (self.dir / run_id).unlink(missing_ok=True)
        return len(at)

    def done_at(self, run_id: str) -> float | None:
        """When the run's claim was marked done (its file's mtime), or None where it is not done."""
        path = self.dir / run_id
        claim = self._read(path)
        if claim is None:  # no claim file (or one being written): done if a batch holds it
            return self.folded_at(run_id)
        try:
            return path.stat().st_mtime if claim.get("state") == "done" else None
        except FileNotFoundError:
            return None

    def done(self, run_id: str) -> None:
        """The run is committed: a line appended to this driver's batch, then its claim file goes."""
        with self._lock:
            self._running.discard(run_id)
        at = time.time()
        self._append({run_id: at})
        self._folded[run_id] = max(at, self._folded.get(run_id, 0.0))
        (self.dir / run_id).unlink(missing_ok=True)

    def _append(self, done: dict[str, float], flush: bool = False) -> None:
        """Lines "run_id when-done" in this driver's batch, in one write (a cut last line is not read),
        closed at once (on NFS the close shows them to other machines); `flush`: to disk, too."""
        self.dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.dir / f"_done-{self.owner['id']}.log", os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            data = "".join(f"{i} {t!r}\n" for i, t in done.items()).encode()
            while data:  # a long fold's lines may take more than one write
                data = data[os.write(fd, data) :]
            if flush:
                os.fsync(fd)
        finally:
            os.close(fd)

    def release(self) -> None:
        """Give back every run still in flight (a stopped driver): a resume can take them at once."""
        with self._lock:
            running, self._running = self._running, set()
        for run_id in running:
            claim = self._read(self.dir / run_id)
            if claim and claim.get("id") == self.owner["id"]:
                (self.dir / run_id).unlink(missing_ok=True)

    def start(self) -> Claims:
        self._thread = threading.Thread(target=self._beat, name="claims-heartbeat", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self.release()

    def _beat(self) -> None:
        while not self._stop.wait(self.ttl / 4):
            with self._lock:
                running = list(self._running)
            for run_id in running:
                try:
                    os.utime(self.dir / run_id)
                except FileNotFoundError:
                    pass


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
