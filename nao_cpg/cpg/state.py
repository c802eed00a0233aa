"""The learned network as a readable YAML file (no pickle): what the thesis stored to reproduce a
gait (N, τ, η, μ and the final xᵢ, yᵢ, ωᵢ, αᵢ, φᵢ) plus everything else the integration uses, so that
``load(save(cpg))`` continues bit for bit where ``cpg`` was.

    # nao_cpg learned CPG network ...  (a comment header)
    format: nao_cpg.cpg.HopfCpg      # what the file is
    version: 1
    source: data/reference_walk      # where the teaching signal came from (or null)
    fundamental_hz: 1.1905...        # Ω/2π the network was initialised with (or null)
    time_s: 120.12                   # network time (learning + reproduction), s
    parameters:                      # every CpgParameters field: N, ε, η, γ, μ, τ, ...
      n_oscillators: 9
      epsilon: 0.9
      ...
    joints:                          # in the network's order
      LHipPitch:
        offset: -0.46...             # c (rad)
        theta0: 412.9...             # θ₀, unwrapped phase of oscillator 0 (rad)
        x: [...]                     # N values each
        y: [...]
        omega: [...]                 # ωᵢ, rad/s
        alpha: [...]                 # αᵢ
        phi: [...]                   # φᵢ, rad
        psi: [...]                   # ψᵢ, reference phase of eq. 3.25 (rad; Rᵢθ₀ for "product")

Floats are written with ``repr`` (PyYAML's float representer: the shortest string that reads back
to the same double), so every value round-trips exactly. Not stored: the teaching sample of the last
``learn_step`` (after loading, the first ``learn_step`` holds its sample unless given ``previous``).
A file that is not such a document (not YAML, another format or version, missing or malformed
fields, wrong lengths, NaN) raises ``CpgFileError`` (a ValueError) naming the file and the problem.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from .network import HopfCpg
from .parameters import CpgParameters

FORMAT = "nao_cpg.cpg.HopfCpg"
VERSION = 1
ARRAYS = ("x", "y", "omega", "alpha", "phi", "psi")


class CpgFileError(ValueError):
    """A CPG state file that cannot be read; the message names the file and the problem."""


def to_dict(cpg: HopfCpg) -> dict:
    """The network as plain Python data (the YAML document)."""
    per_joint = {}
    x, y, psi = cpg.x, cpg.y, cpg.reference_phase()
    for j, name in enumerate(cpg.joints):
        per_joint[name] = {
            "offset": float(cpg.offset[j]),
            "theta0": float(cpg.theta0[j]),
            "x": x[j].tolist(), "y": y[j].tolist(),
            "omega": cpg.omega[j].tolist(), "alpha": cpg.alpha[j].tolist(), "phi": cpg.phi[j].tolist(),
            "psi": psi[j].tolist(),
        }
    return {
        "format": FORMAT,
        "version": VERSION,
        "source": cpg.source,
        "fundamental_hz": cpg.fundamental_hz,
        "time_s": float(cpg.time_s),
        "parameters": cpg.params.as_dict(),
        "joints": per_joint,
    }


def _number(v, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise CpgFileError(f"{what} must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise CpgFileError(f"{what} is {v} (NaN/inf)")
    return v


def from_dict(doc, where: str = "the document") -> HopfCpg:
    """The network described by ``doc`` (as ``to_dict`` makes it); ``where`` names it in errors."""
    def fail(msg: str):
        raise CpgFileError(f"{where}: {msg}")

    if not isinstance(doc, dict):
        fail(f"not a CPG state file (a YAML mapping with format: {FORMAT}), got {type(doc).__name__}")
    if doc.get("format") != FORMAT:
        fail(f"not a CPG state file: format is {doc.get('format')!r}, expected {FORMAT!r}")
    if doc.get("version") != VERSION:
        fail(f"unsupported version {doc.get('version')!r} (this nao_cpg reads version {VERSION})")
    for key in ("parameters", "joints", "time_s"):
        if key not in doc:
            fail(f"missing {key!r}")
    par = doc["parameters"]
    if not isinstance(par, dict):
        fail("'parameters' must be a mapping")
    known = set(CpgParameters.__dataclass_fields__)
    unknown = sorted(set(par) - known)
    missing = sorted(known - set(par))
    if unknown or missing:
        fail(f"parameters: unknown {unknown} / missing {missing}")
    try:
        params = CpgParameters(**par)
    except (TypeError, ValueError) as exc:
        fail(f"parameters: {exc}")
    joints = doc["joints"]
    if not isinstance(joints, dict) or not joints:
        fail("'joints' must be a non-empty mapping of joint name -> state")
    N = params.n_oscillators
    cols = {k: [] for k in ARRAYS + ("offset", "theta0")}
    for name, st in joints.items():
        if not isinstance(name, str) or not isinstance(st, dict):
            fail(f"joint {name!r}: must be a name mapping to its state")
        for key in ARRAYS:
            v = st.get(key)
            if not isinstance(v, list) or len(v) != N:
                fail(f"joint {name!r}: {key} must be a list of n_oscillators={N} numbers, got {v!r}")
            try:
                cols[key].append([_number(e, f"joint {name!r}: {key}") for e in v])
            except CpgFileError as exc:
                fail(str(exc))
        for key in ("offset", "theta0"):
            if key not in st:
                fail(f"joint {name!r}: missing {key!r}")
            try:
                cols[key].append(_number(st[key], f"joint {name!r}: {key}"))
            except CpgFileError as exc:
                fail(str(exc))
        extra = sorted(set(st) - set(cols))
        if extra:
            fail(f"joint {name!r}: unknown keys {extra}")
    try:
        time_s = _number(doc["time_s"], "time_s")
        f0 = doc.get("fundamental_hz")
        f0 = None if f0 is None else _number(f0, "fundamental_hz")
    except CpgFileError as exc:
        fail(str(exc))
    source = doc.get("source")
    if source is not None and not isinstance(source, str):
        fail(f"source must be a string or null, got {source!r}")
    try:
        return HopfCpg(params, np.array(cols["omega"]), alpha=np.array(cols["alpha"]), phi=np.array(cols["phi"]),
                       x=np.array(cols["x"]), y=np.array(cols["y"]), offset=np.array(cols["offset"]),
                       theta0=np.array(cols["theta0"]), psi=np.array(cols["psi"]), joints=tuple(joints),
                       fundamental_hz=f0, source=source, time_s=time_s)
    except ValueError as exc:
        fail(str(exc))


HEADER = ("# nao_cpg learned CPG network (adaptive Hopf oscillators, thesis eqs. 3.21-3.28).\n"
          "# Load with nao_cpg.cpg.load(path). Per joint: offset c (rad), theta0 (unwrapped phase of oscillator 0),\n"
          "# then one value per oscillator of x, y, omega (rad/s), alpha, phi, psi (reference phase of eq. 3.25).\n")


def save(cpg: HopfCpg, path: str | Path) -> Path:
    """Write ``cpg`` to ``path`` (YAML, parent folders created); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = to_dict(cpg)
    joints = {"joints": doc.pop("joints")}
    # the header fields and parameters one per line, each joint's arrays as flow lists
    text = (yaml.safe_dump(doc, sort_keys=False, default_flow_style=False)
            + yaml.safe_dump(joints, sort_keys=False, default_flow_style=None, width=120))
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(HEADER + text, encoding="utf-8")
    tmp.replace(path)
    return path


def load(path: str | Path) -> HopfCpg:
    """The network saved in ``path``; ``CpgFileError`` if it is missing, not YAML or not a CPG file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CpgFileError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CpgFileError(f"{path}: cannot read it: {exc}") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise CpgFileError(f"{path}: not valid YAML: {exc}") from None
    return from_dict(doc, str(path))
