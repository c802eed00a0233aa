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
    calibration:                     # optional: the walker's cmd_vel map (nao-cpg calibrate)
      sagittal: [...]                # swing amplitudes walked, their speeds (m/s), turn rate per unit turn
      vx: [...]
      turn_gain: [...]              # ... turning left; turn_gain_right: the same turning right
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

from nao_cpg.files import read_yaml, write_atomic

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
        **({} if cpg.calibration is None else {"calibration": cpg.calibration}),
        "joints": per_joint,
    }


def _number(v, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise CpgFileError(f"{what} must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise CpgFileError(f"{what} is {v} (NaN/inf)")
    return v


def _fail(message: str):
    raise CpgFileError(message)


# ------------------------------------------------------------------ the validation tables
# Each reader takes the field's value (None when absent) and what has been read so far, and returns
# the value read or raises CpgFileError naming the problem. The tables are checked in order: the
# first problem of a file is the one reported.
def _format(v, read: dict) -> str:
    return v if v == FORMAT else _fail(f"not a CPG state file: format is {v!r}, expected {FORMAT!r}")


def _version(v, read: dict) -> int:
    return v if v == VERSION else _fail(f"unsupported version {v!r} (this nao_cpg reads version {VERSION})")


def _parameters(par, read: dict) -> CpgParameters:
    if not isinstance(par, dict):
        _fail("'parameters' must be a mapping")
    known = set(CpgParameters.__dataclass_fields__)
    unknown, missing = sorted(set(par) - known), sorted(known - set(par))
    if unknown or missing:
        _fail(f"parameters: unknown {unknown} / missing {missing}")
    try:
        return CpgParameters(**par)
    except (TypeError, ValueError) as exc:
        raise CpgFileError(f"parameters: {exc}") from None


def _oscillator_values(v, what: str, n: int) -> list[float]:
    if not isinstance(v, list) or len(v) != n:
        _fail(f"{what} must be a list of n_oscillators={n} numbers, got {v!r}")
    return [_number(e, what) for e in v]


def _joint_number(v, what: str, n: int) -> float:
    return _number(v, what)


#: A joint's fields: key -> (required: its absence is reported as missing, reader(value, what, N)).
JOINT_FIELDS = {**{key: (False, _oscillator_values) for key in ARRAYS},
                "offset": (True, _joint_number), "theta0": (True, _joint_number)}


def _joints(joints, read: dict) -> dict[str, dict]:
    """joint name -> {field: value read}."""
    if not isinstance(joints, dict) or not joints:
        _fail("'joints' must be a non-empty mapping of joint name -> state")
    n = read["parameters"].n_oscillators
    out = {}
    for name, st in joints.items():
        if not isinstance(name, str) or not isinstance(st, dict):
            _fail(f"joint {name!r}: must be a name mapping to its state")
        out[name] = {}
        for key, (required, reader) in JOINT_FIELDS.items():
            if required and key not in st:
                _fail(f"joint {name!r}: missing {key!r}")
            out[name][key] = reader(st.get(key), f"joint {name!r}: {key}", n)
        extra = sorted(set(st) - set(JOINT_FIELDS))
        if extra:
            _fail(f"joint {name!r}: unknown keys {extra}")
    return out


def _optional_number(v, what: str):
    return None if v is None else _number(v, what)


def _source(v, read: dict) -> str | None:
    if v is not None and not isinstance(v, str):
        _fail(f"source must be a string or null, got {v!r}")
    return v


def _calibration(v, read: dict) -> dict | None:
    """The walker's calibration (``nao_cpg.cpg.calibration``), optional."""
    if v is None:
        return None
    from .calibration import Calibration
    try:
        return Calibration.from_dict(v).as_dict()
    except (TypeError, ValueError) as exc:
        raise CpgFileError(f"calibration: {exc}") from None


#: The document's fields: key -> reader(value, fields read so far). The header first, then (once
#: ``REQUIRED`` are all there) the content.
HEADER_FIELDS = {"format": _format, "version": _version}
REQUIRED = ("parameters", "joints", "time_s")
CONTENT_FIELDS = {"parameters": _parameters, "joints": _joints,
                  "time_s": lambda v, read: _number(v, "time_s"),
                  "fundamental_hz": lambda v, read: _optional_number(v, "fundamental_hz"),
                  "source": _source, "calibration": _calibration}


def _read(doc) -> dict:
    """Every field of ``doc`` read and checked (CpgFileError for the first problem)."""
    if not isinstance(doc, dict):
        _fail(f"not a CPG state file (a YAML mapping with format: {FORMAT}), got {type(doc).__name__}")
    read: dict = {}
    for key, reader in HEADER_FIELDS.items():
        read[key] = reader(doc.get(key), read)
    for key in REQUIRED:
        if key not in doc:
            _fail(f"missing {key!r}")
    for key, reader in CONTENT_FIELDS.items():
        read[key] = reader(doc.get(key), read)
    return read


def from_dict(doc, where: str = "the document") -> HopfCpg:
    """The network described by ``doc`` (as ``to_dict`` makes it); ``where`` names it in errors."""
    try:
        read = _read(doc)
        joints = read["joints"]
        cols = {key: np.array([st[key] for st in joints.values()]) for key in JOINT_FIELDS}
        return HopfCpg(read["parameters"], cols["omega"], alpha=cols["alpha"], phi=cols["phi"], x=cols["x"],
                       y=cols["y"], offset=cols["offset"], theta0=cols["theta0"], psi=cols["psi"],
                       joints=tuple(joints), fundamental_hz=read["fundamental_hz"], source=read["source"],
                       time_s=read["time_s"], calibration=read["calibration"])
    except ValueError as exc:  # a CpgFileError from the tables, or the network refusing the state
        raise CpgFileError(f"{where}: {exc}") from None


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
    return write_atomic(path, HEADER + text)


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
        doc = read_yaml(text)
    except yaml.YAMLError as exc:
        raise CpgFileError(f"{path}: not valid YAML: {exc}") from None
    return from_dict(doc, str(path))
