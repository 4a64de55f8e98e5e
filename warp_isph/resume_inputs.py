"""What a resume takes from its checkpoint rather than from disk: the motion table the run used, and
the check that the case file did not change since."""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path

import numpy as np

from .case import Case
from .errors import CaseError
from .motion import TableMotion

log = logging.getLogger("warp_isph.runner")


_TABLE = "motion_table."


def motion_table_arrays(motion) -> dict[str, np.ndarray]:
    """A motion table's samples, to keep in the checkpoint (a resume must not re-read the CSV)."""
    if not isinstance(motion, TableMotion):
        return {}
    return {f"{_TABLE}time": motion.time, **{f"{_TABLE}{k}": v for k, v in motion.columns.items()}}


def stored_motion(case: Case, arrays: dict[str, np.ndarray], meta: dict):
    """The motion the interrupted run used: a table from the checkpoint (warning when the CSV on disk
    now differs or is gone), otherwise the case's own (None: no table)."""
    if f"{_TABLE}time" not in arrays:
        return None
    table = case.data.get("motion") or {}
    stored = TableMotion(arrays[f"{_TABLE}time"],
                         {k[len(_TABLE):]: v for k, v in arrays.items() if k.startswith(_TABLE) and k != f"{_TABLE}time"},
                         pivot=table.get("pivot", (0.0, 0.0, 0.0)), source="motion table stored in the checkpoint")
    path = Path(case.base_dir) / str(table.get("file", ""))
    try:
        on_disk = TableMotion.from_csv(path)
        same = (np.array_equal(on_disk.time, stored.time) and on_disk.columns.keys() == stored.columns.keys()
                and all(np.array_equal(on_disk.columns[k], stored.columns[k]) for k in stored.columns))
    except CaseError:
        same = False
    if not same:
        log.warning("the motion table %s changed (or is gone) since the run started: the resume uses the table "
                    "stored in the checkpoint", path)
    return stored


def file_sha(source) -> str | None:
    """SHA-256 of the case file ``source`` (None for a built-in case or a missing file)."""
    path = Path(str(source))
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None
    except OSError:
        return None


def warn_edited_case(case: Case, meta: dict) -> None:
    before = meta.get("case_file_sha")
    if before is not None and file_sha(meta.get("case_source", "")) != before:
        log.warning("%s was edited (or removed) since the run started: the resume uses the case stored in the "
                    "checkpoint", meta.get("case_source"))
