"""The results table of a sweep, ``DIR/results.csv``: its name and its reader.

Both the sweep (:mod:`snake_study.sweep`, which appends a row per run) and the claims
(:mod:`snake_study.sweep_claims`, which read them back) use it, so neither imports the other.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

__all__ = ["RESULTS_FILE", "read_results"]

#: File name of the results table in DIR.
RESULTS_FILE = "results.csv"


def read_results(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    """Header and rows of a results.csv. A last line without its newline (the sweep was
    killed while writing it) is cut off the file first."""
    raw = path.read_bytes()
    if raw and not raw.endswith(b"\n"):
        raw = raw[: raw.rfind(b"\n") + 1]
        path.write_bytes(raw)
    reader = csv.reader(io.StringIO(raw.decode()))
    rows = list(reader)
    if not rows:
        return [], []
    header = rows[0]
    return header, [dict(zip(header, r, strict=False)) for r in rows[1:] if len(r) == len(header)]
