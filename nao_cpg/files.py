"""Files of the package and files the package writes: found in the source tree or the installed
share folder; written atomically."""
from __future__ import annotations

import os
import sys
from pathlib import Path

SOURCE_TREE = Path(__file__).resolve().parents[1]


def package_file(relative: str | Path) -> Path:
    """``relative`` (e.g. ``urdf/nao.urdf``) in the source tree, else in ``share/nao_cpg`` of this
    Python's prefix or of an AMENT_PREFIX_PATH entry (an installed package). FileNotFoundError
    names every place it looked."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    candidates = [SOURCE_TREE / relative] + [Path(p) / "share" / "nao_cpg" / relative for p in prefixes]
    for cand in candidates:
        if cand.exists():
            return cand
    raise FileNotFoundError(f"{relative} not found (looked in {', '.join(map(str, candidates))})")


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file renamed over it (synced first): a reader
    sees the old file or the new one, never a part; an OSError leaves no temporary file behind."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data.encode("utf-8") if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise
    return path
