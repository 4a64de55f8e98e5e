"""The files of a run folder: checkpoints, the folder's lock, CSVs continued after a checkpoint.

* :func:`write_checkpoint` / :func:`read_checkpoint`: ``checkpoint.npz`` (written
  atomically) with ``checkpoint.json`` beside it;
* :class:`RunLock`: ``.warp-isph.lock``, held by the one run or resume writing into
  a folder (its pid and host); a lock whose process is gone is stale and taken over;
* :func:`csv_checksum`, :func:`check_continuable`, :class:`AppendCsvFile`: a CSV of
  an interrupted run is checked against its size and CRC-32 at the checkpoint
  *before* anything is cut, then cut back to that size and appended to.
"""

from __future__ import annotations

import csv
import json
import logging
import os
import socket
import time as _time
import zlib
from pathlib import Path

import numpy as np

from .errors import CaseError
from .outputs import _CsvFile

log = logging.getLogger(__name__)

CHECKPOINT_NAME = "checkpoint.npz"
CHECKPOINT_FORMAT = "warp_isph checkpoint"
CHECKPOINT_VERSION = 1
LOCK_NAME = ".warp-isph.lock"


def atomic_write(path: Path, write) -> None:
    """Write ``path`` through a temporary file in the same folder and os.replace it."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_json(path: Path, data: dict) -> None:
    """``data`` as indented JSON into ``path``, atomically."""
    atomic_write(path, lambda fh: fh.write(json.dumps(data, indent=2).encode()))


def read_json(path: Path):
    """The JSON value in ``path``; None when the file is missing or is not JSON."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def read_summary(out_dir: Path) -> dict:
    """A run folder's ``summary.json`` ({} when there is none, or it cannot be read)."""
    return read_json(Path(out_dir) / "summary.json") or {}


def write_checkpoint(out_dir: Path, arrays: dict[str, np.ndarray], meta: dict) -> Path:
    """``out_dir/checkpoint.npz`` (everything; atomic) and ``checkpoint.json`` (the metadata, to read)."""
    out_dir = Path(out_dir)
    meta = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, **meta}
    text = json.dumps(meta)
    path = out_dir / CHECKPOINT_NAME
    atomic_write(path, lambda fh: np.savez(fh, meta=np.array(text), **arrays))
    write_json(out_dir / "checkpoint.json", meta)
    return path


def read_checkpoint(out_dir: Path) -> tuple[dict[str, np.ndarray], dict]:
    """(arrays, metadata) of ``out_dir/checkpoint.npz``; CaseError when missing or unreadable."""
    path = Path(out_dir) / CHECKPOINT_NAME
    if not path.is_file():
        raise CaseError(f"{out_dir}: no {CHECKPOINT_NAME}; allowed: the output folder of a run that was "
                        "interrupted or ran with --checkpoint-every")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(str(arrays.pop("meta")))
    except Exception:  # noqa: BLE001 - any damage is the same message
        raise CaseError(f"{path}: damaged or not a warp-isph checkpoint (cannot be read as one); allowed: a "
                        "checkpoint written by warp-isph (rerun the case with warp-isph run)") from None
    if meta.get("format") != CHECKPOINT_FORMAT or meta.get("version") != CHECKPOINT_VERSION:
        raise CaseError(f"{path}: not a warp_isph checkpoint of version {CHECKPOINT_VERSION}; allowed: a "
                        "checkpoint written by this version of warp-isph")
    return arrays, meta


def csv_checksum(path: Path, size: int) -> int:
    """CRC-32 of the first ``size`` bytes of ``path`` (0 for a missing file)."""
    crc = 0
    try:
        with open(path, "rb") as fh:
            left = size
            while left > 0:
                chunk = fh.read(min(left, 1 << 20))
                if not chunk:
                    break
                crc = zlib.crc32(chunk, crc)
                left -= len(chunk)
    except OSError:
        return 0
    return crc


def check_continuable(path: Path, size: int, checksum: int | None) -> None:
    """CaseError, changing nothing, unless ``path`` begins with the ``size`` bytes it had at the
    checkpoint (same CRC-32 where the checkpoint has one; ending with a full row)."""
    path = Path(path)
    allowed = "allowed: the files the checkpointed run wrote, as it left them"
    if not path.is_file():
        raise CaseError(f"{path}: missing; {allowed}")
    have = path.stat().st_size
    if have < size:
        raise CaseError(f"{path}: {have} bytes, shorter than at the checkpoint ({size} bytes); {allowed}")
    if size:
        with open(path, "rb") as fh:
            fh.seek(size - 1)
            if fh.read(1) != b"\n":
                raise CaseError(f"{path}: does not end with a full row at the checkpoint's size; {allowed}")
    if checksum is not None and csv_checksum(path, size) != checksum:
        raise CaseError(f"{path}: its first {size} bytes changed since the checkpoint; {allowed}")


class AppendCsvFile(_CsvFile):
    """A CSV file of an interrupted run (checked with :func:`check_continuable` first), cut back
    to its size at the checkpoint and appended to."""

    def __init__(self, path: Path, size: int):
        self.path = Path(path)
        with open(self.path, "r+b") as fh:
            fh.truncate(size)
        self._fh = open(self.path, "a", newline="")
        self._w = csv.writer(self._fh)


class RunLock:
    """``with RunLock(folder):`` -- the one run writing into ``folder``.

    CaseError when another live process holds the folder (same host: its pid exists;
    another host: assumed alive). A lock left by a process that is gone (killed) is
    stale: it is taken over with a warning.
    """

    def __init__(self, folder: Path):
        self.path = Path(folder) / LOCK_NAME
        self._held = False

    def __enter__(self) -> "RunLock":
        me = {"pid": os.getpid(), "host": socket.gethostname(), "started": _time.strftime("%Y-%m-%dT%H:%M:%S")}
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = self._holder()
                if holder is not None and self._alive(holder):
                    raise CaseError(f"{self.path.parent}: another warp-isph run (pid {holder.get('pid')} on "
                                    f"{holder.get('host')}, since {holder.get('started')}) is writing into this "
                                    f"folder; allowed: a folder no other run uses (or delete {self.path} if that "
                                    "run is gone)") from None
                log.warning("%s: taking over the lock of a run that is gone (%s)", self.path.parent,
                            f"pid {holder.get('pid')}" if holder else "unreadable lock")
                try:
                    self.path.unlink()
                except FileNotFoundError:
                    pass
                continue
            with os.fdopen(fd, "w") as fh:
                json.dump(me, fh)
            self._held = True
            return self
        raise CaseError(f"{self.path}: cannot take the folder's lock; allowed: a folder no other run uses")

    def __exit__(self, *exc) -> None:
        if self._held:
            try:
                self.path.unlink()
            except FileNotFoundError:
                pass
            self._held = False

    def _holder(self) -> dict | None:
        data = read_json(self.path)
        return data if isinstance(data, dict) else None

    @staticmethod
    def _alive(holder: dict) -> bool:
        if holder.get("host") != socket.gethostname():
            return True
        pid = holder.get("pid")
        if not isinstance(pid, int) or pid <= 0:
            return False
        if pid == os.getpid():
            return True
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True
