"""MF 6.1 / 6.2 / 5.2 coefficient set: which keys exist, their defaults, and validation of a parsed ``.tir``.

Absent and blank keys are read as MFeval 4.3.1's ``readTIR`` reads them:

- a key **absent** from the file takes MFeval's built-in default (:data:`MFEVAL_DEFAULTS`; e.g. scaling
  factors 1, ``FZMIN`` 100 N, ``FZMAX`` 10 kN, ``BREFF`` 8.4, ``Q_FZ2`` 1e-4, ``INFLPRES`` 220 kPa; every key
  not listed there 0);
- a key written **blank** (``KEY =`` with no value, as obfuscated TTC fits ship) is not given: its value is
  NaN. One :class:`~suspension_analysis.tyre.errors.TirWarning` names every blank key. The outputs whose
  equations read a blank key are NaN (e.g. blank ``VERTICAL_STIFFNESS``: Re, 2a, 2b NaN, rho 0, Cz Inf, as
  MFeval); a blank validity limit (``FZMIN``, ``ALPMAX``, ...) switches that limit off, as MFeval's
  comparisons with NaN do. The file is refused only when Fx or Fy cannot be computed without a blank key
  (the error names it).

An explicit ``nan`` / ``inf`` value is refused (only validity limits may be infinite: an open range).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

from suspension_analysis.tyre.errors import TirError, TirWarning
from suspension_analysis.tyre.tir import TirFile, read_tir

SECTIONS: dict[str, tuple[str, ...]] = {
    "MODEL": ("FITTYP", "LONGVL", "VXLOW"),
    "DIMENSION": ("UNLOADED_RADIUS", "WIDTH", "ASPECT_RATIO", "RIM_RADIUS", "RIM_WIDTH"),
    "OPERATING_CONDITIONS": ("INFLPRES", "NOMPRES"),
    "VERTICAL": (
        "FNOMIN",
        "VERTICAL_STIFFNESS",
        "VERTICAL_DAMPING",
        "BREFF",
        "DREFF",
        "FREFF",
        "Q_RE0",
        "Q_V1",
        "Q_V2",
        "Q_FZ2",
        "Q_FCX",
        "Q_FCY",
        "Q_CAM",
        "PFZ1",
        "BOTTOM_OFFST",
        "BOTTOM_STIFF",
        "Q_FCY2",
        "Q_CAM1",
        "Q_CAM2",
        "Q_CAM3",
        "Q_FYS1",
        "Q_FYS2",
        "Q_FYS3",
    ),
    "STRUCTURAL": (
        "LONGITUDINAL_STIFFNESS",
        "LATERAL_STIFFNESS",
        "PCFX1",
        "PCFX2",
        "PCFX3",
        "PCFY1",
        "PCFY2",
        "PCFY3",
    ),
    "CONTACT_PATCH": ("Q_RA1", "Q_RA2", "Q_RB1", "Q_RB2", "Q_A1", "Q_A2"),
    "INFLATION_PRESSURE_RANGE": ("PRESMIN", "PRESMAX"),
    "VERTICAL_FORCE_RANGE": ("FZMIN", "FZMAX"),
    "LONG_SLIP_RANGE": ("KPUMIN", "KPUMAX"),
    "SLIP_ANGLE_RANGE": ("ALPMIN", "ALPMAX"),
    "INCLINATION_ANGLE_RANGE": ("CAMMIN", "CAMMAX"),
    "SCALING_COEFFICIENTS": (
        "LFZO",
        "LCX",
        "LMUX",
        "LEX",
        "LKX",
        "LHX",
        "LVX",
        "LCY",
        "LMUY",
        "LEY",
        "LKY",
        "LHY",
        "LVY",
        "LTR",
        "LRES",
        "LXAL",
        "LYKA",
        "LVYKA",
        "LS",
        "LKYC",
        "LKZC",
        "LVMX",
        "LMX",
        "LMY",
        "LMP",
        "LSGKP",
        "LSGAL",
    ),
    "LONGITUDINAL_COEFFICIENTS": (
        "PCX1",
        "PDX1",
        "PDX2",
        "PDX3",
        "PEX1",
        "PEX2",
        "PEX3",
        "PEX4",
        "PKX1",
        "PKX2",
        "PKX3",
        "PHX1",
        "PHX2",
        "PVX1",
        "PVX2",
        "PPX1",
        "PPX2",
        "PPX3",
        "PPX4",
        "PTX1",
        "PTX2",
        "PTX3",
        "RBX1",
        "RBX2",
        "RBX3",
        "RCX1",
        "REX1",
        "REX2",
        "RHX1",
    ),
    "OVERTURNING_COEFFICIENTS": tuple(f"QSX{i}" for i in range(1, 15)) + ("PPMX1",),
    "LATERAL_COEFFICIENTS": (
        "PCY1",
        "PDY1",
        "PDY2",
        "PDY3",
        "PEY1",
        "PEY2",
        "PEY3",
        "PEY4",
        "PEY5",
        "PKY1",
        "PKY2",
        "PKY3",
        "PKY4",
        "PKY5",
        "PKY6",
        "PKY7",
        "PHY1",
        "PHY2",
        "PHY3",
        "PTY1",
        "PTY2",
        "PVY1",
        "PVY2",
        "PVY3",
        "PVY4",
        "PPY1",
        "PPY2",
        "PPY3",
        "PPY4",
        "PPY5",
        "RBY1",
        "RBY2",
        "RBY3",
        "RBY4",
        "RCY1",
        "REY1",
        "REY2",
        "RHY1",
        "RHY2",
        "RVY1",
        "RVY2",
        "RVY3",
        "RVY4",
        "RVY5",
        "RVY6",
    ),
    "ROLLING_COEFFICIENTS": tuple(f"QSY{i}" for i in range(1, 9)),
    "ALIGNING_COEFFICIENTS": (
        "QBZ1",
        "QBZ2",
        "QBZ3",
        "QBZ4",
        "QBZ5",
        "QBZ9",
        "QBZ10",
        "QCZ1",
        "QDZ1",
        "QDZ2",
        "QDZ3",
        "QDZ4",
        "QDZ6",
        "QDZ7",
        "QDZ8",
        "QDZ9",
        "QDZ10",
        "QDZ11",
        "QEZ1",
        "QEZ2",
        "QEZ3",
        "QEZ4",
        "QEZ5",
        "QHZ1",
        "QHZ2",
        "QHZ3",
        "QHZ4",
        "PPZ1",
        "PPZ2",
        "SSZ1",
        "SSZ2",
        "SSZ3",
        "SSZ4",
    ),
    "TURNSLIP_COEFFICIENTS": (
        "PDXP1",
        "PDXP2",
        "PDXP3",
        "PKYP1",
        "PDYP1",
        "PDYP2",
        "PDYP3",
        "PDYP4",
        "PHYP1",
        "PHYP2",
        "PHYP3",
        "PHYP4",
        "PECP1",
        "PECP2",
        "QDTP1",
        "QCRP1",
        "QCRP2",
        "QBRP1",
        "QDRP1",
    ),
}
"""Every coefficient the MF 6.1 / 6.2 / 5.2 model reads, by the section it normally lives in (the ``Q_FCY2``,
``Q_CAM1..3``, ``Q_FYS1..3`` terms of ``[VERTICAL]`` are read by the MF 6.2 loaded-radius model only; PHY3,
PTX1..3, PTY1..2, LSGKP, LSGAL, Q_A1, Q_A2 by MF 5.2 only)."""

MANDATORY: tuple[str, ...] = ("FITTYP",)
"""Keys that must be present and given: the Magic Formula version decides which equations apply. Every other
key has MFeval's default when absent; a blank one is refused only if the forces need it."""

SUPPORTED_FITTYP: tuple[int, ...] = (61, 62, 6, 21)
"""MF versions evaluated, as MFeval 4.3.1 evaluates them: 61 (MF 6.1); 62 (MF 6.2: the MF 6.1 force and
moment equations, the MF 6.2 loaded-radius model); 6 and 21 (MF 5.2 / PAC2002: the MF 6.1 equations with
MF 5.2's SHy camber term, My, Mz, contact patch and relaxation lengths)."""

_INF = math.inf
MFEVAL_DEFAULTS: Mapping[str, float] = MappingProxyType({
    "LONGVL": 16.7, "VXLOW": 1.0, "UNLOADED_RADIUS": 0.3135, "WIDTH": 0.205, "ASPECT_RATIO": 0.6,
    "RIM_RADIUS": 0.1905, "RIM_WIDTH": 0.152, "INFLPRES": 220000.0, "NOMPRES": 220000.0, "FNOMIN": 4000.0,
    "VERTICAL_STIFFNESS": 200000.0, "VERTICAL_DAMPING": 50.0, "BREFF": 8.4, "DREFF": 0.27, "FREFF": 0.07,
    "Q_RE0": 1.0, "Q_FZ2": 0.0001, "BOTTOM_OFFST": 0.01, "BOTTOM_STIFF": 2000000.0,
    "LONGITUDINAL_STIFFNESS": 300000.0, "LATERAL_STIFFNESS": 100000.0, "Q_RA1": 0.5, "Q_RA2": 1.0, "Q_RB1": 1.0,
    "Q_RB2": -1.0, "PRESMIN": 10000.0, "PRESMAX": 1000000.0, "FZMIN": 100.0, "FZMAX": 10000.0, "KPUMIN": -1.5,
    "KPUMAX": 1.5, "ALPMIN": -1.5, "ALPMAX": 1.5, "CAMMIN": -0.175, "CAMMAX": 0.175, "LFZO": 1.0, "LCX": 1.0,
    "LMUX": 1.0, "LEX": 1.0, "LKX": 1.0, "LHX": 1.0, "LVX": 1.0, "LCY": 1.0, "LMUY": 1.0, "LEY": 1.0, "LKY": 1.0,
    "LHY": 1.0, "LVY": 1.0, "LTR": 1.0, "LRES": 1.0, "LXAL": 1.0, "LYKA": 1.0, "LVYKA": 1.0, "LS": 1.0,
    "LKYC": 1.0, "LKZC": 1.0, "LVMX": 1.0, "LMX": 1.0, "LMY": 1.0, "LMP": 1.0, "PCX1": 1.65, "PDX1": 1.3,
    "PDX2": -0.15, "PKX1": 20.0, "RBX1": 20.0, "RBX2": 15.0, "RCX1": 1.0, "QSX4": 5.0, "QSX5": 1.0, "QSX6": 10.0,
    "QSX9": 0.4, "QSX11": 5.0, "PCY1": 1.3, "PDY1": 1.1, "PDY2": -0.15, "PKY1": -20.0, "PKY2": 1.0, "PKY4": 2.0,
    "PKY6": -1.0, "RBY1": 10.0, "RBY2": 10.0, "RCY1": 1.0, "RVY4": 20.0, "RVY5": 2.0, "RVY6": 10.0, "QSY1": 0.01,
    "QSY3": 0.0004, "QSY4": 4e-05, "QSY7": 0.85, "QSY8": -0.4, "QBZ1": 10.0, "QBZ9": 10.0, "QCZ1": 1.1,
    "QDZ1": 0.12, "QDZ8": -0.05, "PDXP1": 0.4, "PKYP1": 1.0, "PDYP1": 0.4, "PHYP1": 1.0, "PHYP2": 0.15,
    "PHYP4": -4.0, "PECP1": 0.5, "QDTP1": 10.0, "QCRP1": 0.2, "QCRP2": 0.1, "QBRP1": 0.1, "QDRP1": 1.0,
    "LSGKP": 1.0, "LSGAL": 1.0,
})  # fmt: skip
"""MFeval 4.3.1 ``readTIR``'s built-in values of the keys the model reads, where not 0 (every other key's is 0):
what a key absent from the file is worth."""

RANGE_KEYS: tuple[str, ...] = (
    "PRESMIN", "PRESMAX", "FZMIN", "FZMAX", "KPUMIN", "KPUMAX", "ALPMIN", "ALPMAX", "CAMMIN", "CAMMAX",
)  # fmt: skip
"""Validity-range limits: the only coefficients that may be infinite (an open range); blank switches one off."""

KEY_SECTION: dict[str, str] = {k: s for s, keys in SECTIONS.items() for k in keys}

_OPEN_RANGES = frozenset(RANGE_KEYS)


@dataclass(frozen=True)
class TyreParameters:
    """A complete, validated MF coefficient set (SI units, as in the file's ``[UNITS]``).

    ``values`` maps every key of :data:`SECTIONS` (and any extra numeric key of the file) to a float, NaN for
    the keys the file leaves blank (listed in ``blank``, file order); ``tyreside`` is the file's ``TYRESIDE``
    (informative only: MF coefficients are side-specific).
    """

    values: Mapping[str, float]
    tyreside: str = "LEFT"
    source: str | None = None
    tir: TirFile | None = field(default=None, compare=False, repr=False)
    blank: tuple[str, ...] = ()

    def __getitem__(self, key: str) -> float:
        return self.values[key]

    @property
    def fittyp(self) -> int:
        return int(self.values["FITTYP"])

    def replace(self, **changes: float) -> TyreParameters:
        """A copy with some coefficients changed, e.g. ``p.replace(LMUX=0.7, LMUY=0.7)`` for a wet track."""
        unknown = [k for k in changes if k not in self.values]
        if unknown:
            raise TirError(f"unknown coefficient(s) {', '.join(unknown)}", key=unknown[0])
        new = dict(self.values)
        new.update({k: float(v) for k, v in changes.items()})
        blank = tuple(k for k in self.blank if k not in changes)
        return TyreParameters(MappingProxyType(new), self.tyreside, self.source, self.tir, blank)

    def to_tir(self) -> TirFile:
        """A :class:`TirFile` with these values (the source file's layout and comments when known)."""
        import copy

        tir = copy.deepcopy(self.tir) if self.tir is not None else TirFile()
        if tir.find("FILE_TYPE") is None:
            tir.set("FILE_TYPE", "tir", "MDI_HEADER")
            tir.set("FILE_VERSION", 3.0, "MDI_HEADER")
            tir.set("FILE_FORMAT", "ASCII", "MDI_HEADER")
        for key, value in self.values.items():
            if math.isinf(value) and tir.find(key) is None:
                continue  # open range: leave the key out, as it was
            # a blank key stays blank (None), so that the file reads back the same
            tir.set(key, None if key in self.blank else value, KEY_SECTION.get(key, "UNKNOWN"))
        return tir


def parameters_from_tir(tir: TirFile) -> TyreParameters:
    """Validate ``tir`` and complete it with MFeval's defaults (see the module docstring). Blank keys become
    NaN, with one :class:`TirWarning` naming them. Raises :class:`TirError` naming key and line."""
    entries = tir.entries()
    for key in MANDATORY:
        e = entries.get(key)
        if e is None or e.value is None:
            raise TirError(
                "mandatory coefficient missing or blank (the Magic Formula version)",
                key=key,
                line=None if e is None else e.line,
                path=tir.path,
            )
    values: dict[str, float] = {}
    blank: list[str] = []
    for key, e in entries.items():
        if isinstance(e.value, str):
            if key in KEY_SECTION:
                raise TirError(
                    f"expected a number, found string {e.value!r}", key=key, line=e.line, path=tir.path
                )
            continue
        if e.value is None:
            if key in KEY_SECTION:
                blank.append(key)
                values[key] = math.nan  # not given: MFeval's str2double('') is NaN
            continue
        number = float(e.value)
        # A NaN (or an infinite coefficient) written as a value is a broken file, not a field left out;
        # only the validity-range limits may be infinite (an open range).
        if key in KEY_SECTION and (math.isnan(number) or (math.isinf(number) and key not in _OPEN_RANGES)):
            raise TirError(f"must be a finite number, got {number:g}", key=key, line=e.line, path=tir.path)
        values[key] = number
    for key in KEY_SECTION:
        if key not in values:
            values[key] = MFEVAL_DEFAULTS.get(key, 0.0)
    fit = values["FITTYP"]
    e_fit = entries["FITTYP"]
    if fit == 52.0:
        raise TirError(
            "FITTYP = 52 is not a version MFeval knows; MF 5.2 / PAC2002 files are FITTYP = 6 or 21",
            key="FITTYP",
            line=e_fit.line,
            path=tir.path,
        )
    if fit not in SUPPORTED_FITTYP:
        raise TirError(
            f"unknown Magic Formula version FITTYP = {fit:g} (supported: 61, 62, 6 and 21)",
            key="FITTYP",
            line=e_fit.line,
            path=tir.path,
        )
    for key in ("UNLOADED_RADIUS", "FNOMIN", "NOMPRES", "LONGVL", "VERTICAL_STIFFNESS"):
        if not values[key] > 0 and key not in blank:
            e = entries[key]
            raise TirError(f"must be > 0, got {values[key]:g}", key=key, line=e.line, path=tir.path)
    if values["LFZO"] <= 0:
        raise TirError("scaling factor LFZO must be > 0", key="LFZO", path=tir.path)
    for lo, hi in (
        ("PRESMIN", "PRESMAX"),
        ("FZMIN", "FZMAX"),
        ("KPUMIN", "KPUMAX"),
        ("ALPMIN", "ALPMAX"),
        ("CAMMIN", "CAMMAX"),
    ):
        if values[lo] > values[hi]:
            raise TirError(
                f"range {lo} = {values[lo]:g} > {hi} = {values[hi]:g}",
                key=lo,
                line=entries[lo].line if lo in entries else None,
                path=tir.path,
            )
    _check_units(tir)
    if blank:
        culprit = _force_blocking_blank(values, blank)
        if culprit is not None:
            key, force = culprit
            raise TirError(
                f"blank, and {force} cannot be computed without it", key=key, line=entries[key].line, path=tir.path
            )
        warnings.warn(
            TirWarning(
                f"{tir.path or '.tir file'}: blank (not given, NaN): {', '.join(blank)}; "
                "the outputs that need them are NaN"
            ),
            stacklevel=3,
        )
    side = tir.get("TYRESIDE", "LEFT")
    return TyreParameters(MappingProxyType(values), str(side).upper(), tir.path, tir, tuple(blank))


def _probe_forces(values: Mapping[str, float]) -> tuple[bool, bool]:
    """Whether Fx and Fy are finite over a small grid of loads, slips, cambers and modes (111, 121, 211)."""
    from suspension_analysis.tyre.coefficients import MF61Coefficients
    from suspension_analysis.tyre.mf61 import Mode, evaluate

    fnomin = values["FNOMIN"] if math.isfinite(values["FNOMIN"]) else 4000.0
    grid = np.meshgrid(
        fnomin * np.array([0.3, 1.0, 1.6]), [-0.1, 0.0, 0.1], [-0.1, 0.0, 0.1], [-0.03, 0.03], indexing="ij"
    )
    fz, kappa, alpha, gamma = (g.ravel() for g in grid)
    p = values["NOMPRES"]  # a pressure given by the caller; a blank INFLPRES only leaves the default NaN
    fx_ok = fy_ok = True
    with np.errstate(all="ignore"):
        for mode in (Mode(True, False, False), Mode(True, True, False), Mode(False, False, False)):
            c = MF61Coefficients.from_values(values, mode.limits)
            r = evaluate(c, fz, kappa, alpha, gamma, 0.0, 16.7, p, mode=mode, forces_only=True)
            fx_ok &= bool(np.all(np.isfinite(r["fx"])))
            fy_ok &= bool(np.all(np.isfinite(r["fy"])))
    return fx_ok, fy_ok


def _force_blocking_blank(values: Mapping[str, float], blank: list[str]) -> tuple[str, str] | None:
    """The first blank key without which Fx or Fy cannot be computed, with the force's name; None if none.

    Each blank key is tried alone (the other blank keys at MFeval's default), so the culprit is named even
    when several blank keys would each make the forces NaN."""
    fx_ok, fy_ok = _probe_forces(values)
    if fx_ok and fy_ok:
        return None
    for key in blank:
        trial = {k: (MFEVAL_DEFAULTS.get(k, 0.0) if k in blank and k != key else v) for k, v in values.items()}
        fx_k, fy_k = _probe_forces(trial)
        if not (fx_k and fy_k):
            return key, " and ".join(name for name, ok in (("Fx", fx_k), ("Fy", fy_k)) if not ok)
    return blank[0], " and ".join(name for name, ok in (("Fx", fx_ok), ("Fy", fy_ok)) if not ok)


def load_parameters(path: str | Path) -> TyreParameters:
    """Read ``path`` and return its validated coefficient set."""
    return parameters_from_tir(read_tir(path))


_SI_UNITS = {
    "LENGTH": ("meter", "metre", "m"),
    "FORCE": ("newton", "n"),
    "ANGLE": ("radians", "radian", "rad"),
    "MASS": ("kg", "kilogram"),
    "TIME": ("second", "sec", "s"),
}


def _check_units(tir: TirFile) -> None:
    """Refuse files whose [UNITS] are not SI (coefficients would need converting, which is not done)."""
    units = tir.section("UNITS")
    if units is None:
        return
    for e in units.entries:
        allowed = _SI_UNITS.get(e.key)
        if allowed is not None and isinstance(e.value, str) and e.value.strip().lower() not in allowed:
            raise TirError(
                f"unit {e.value!r} is not SI ({allowed[0]} expected); convert the file first",
                key=e.key,
                line=e.line,
                path=tir.path,
            )
