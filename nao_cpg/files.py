"""Files of the package and files the package writes: found in the source tree or the installed
share folder; written atomically; YAML read with libyaml's parser."""
from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import IO, Any

import yaml

SOURCE_TREE = Path(__file__).resolve().parents[1]
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def read_yaml(source: str | bytes | IO) -> Any:
    """``yaml.safe_load``, with libyaml's parser where PyYAML has it: the same documents for a tenth
    of the CPU (every node reads the facts table when it starts: 0.09 CPU-s with the Python parser)."""
    return yaml.load(source, Loader=_SAFE_LOADER)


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
