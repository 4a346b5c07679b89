"""A sweep's files: records and maps written atomically (temp file + rename), read back.

The client writes every result into ``DIR`` as it arrives (``DIR/runs/<run key>.json``,
``DIR/maps/<case key>.db``); an interrupted sweep reads them back (:func:`load_records`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temp file and a rename."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    tmp.replace(path)


def _json_default(v: Any) -> Any:
    if hasattr(v, "item"):
        return v.item()
    if isinstance(v, tuple | set):
        return list(v)
    raise TypeError(f"not JSON-serialisable: {type(v).__name__}")


def write_json(path: Path, obj: Any) -> None:
    atomic_write(path, json.dumps(obj, default=_json_default, indent=1).encode())


def load_records(runs_dir: Path) -> dict[str, dict]:
    """Records in ``DIR/runs`` by key (unreadable files are left out: they run again)."""
    out: dict[str, dict] = {}
    for p in sorted(runs_dir.glob("*.json")):
        try:
            rec = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(rec, dict) and isinstance(rec.get("key"), str):
            out[rec["key"]] = rec
    return out
