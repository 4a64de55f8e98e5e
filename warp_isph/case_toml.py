"""Write a case (a resolved case dict, :meth:`warp_isph.case.Case.to_dict`) as a TOML case file."""

from __future__ import annotations

import json
import math
from pathlib import Path


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"a case value {v!r} cannot be written to TOML")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items() if x is not None) + " }"
    raise ValueError(f"a case value of type {type(v).__name__} cannot be written to TOML")


def case_toml(data: dict) -> str:
    """TOML text of a case dict: top-level keys first, then one ``[table]`` per nested dict
    (lists of tables written inline); None values are left out (the defaults apply)."""
    lines = [f"{k} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict) and v is not None]
    for k, v in data.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]"] + [f"{kk} = {_value(vv)}" for kk, vv in v.items() if vv is not None]
    return "\n".join(lines) + "\n"


def write_case(data: dict, path: str | Path) -> Path:
    """Write ``data`` to ``path`` as a case file (:func:`case_toml`); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(case_toml(data))
    return path
