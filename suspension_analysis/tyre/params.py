"""MF 6.1 coefficient set: which keys exist, their defaults, and validation of a parsed ``.tir``.

Defaults for keys missing from a file: scaling factors (``L*``) 1; validity ranges open (``±inf``,
``FZMIN`` 0); ``VXLOW`` 1 m/s; ``INFLPRES`` = ``NOMPRES``; ``Q_RE0`` 1; the turn-slip parameters take
the values recommended in Pacejka (2012) §4.3.3 / the MF-Tyre manual (e.g. ``PDXP1`` = ``PDYP1`` = 0.4,
``QDTP1`` = 10); every other coefficient 0 (its term vanishes).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from suspension_analysis.tyre.errors import TirError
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
    "CONTACT_PATCH": ("Q_RA1", "Q_RA2", "Q_RB1", "Q_RB2"),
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
"""Every coefficient the MF 6.1 model reads, by the section it normally lives in."""

MANDATORY: tuple[str, ...] = (
    "FITTYP",
    "UNLOADED_RADIUS",
    "FNOMIN",
    "NOMPRES",
    "LONGVL",
    "VERTICAL_STIFFNESS",
    "PCX1",
    "PDX1",
    "PKX1",
    "PCY1",
    "PDY1",
    "PKY1",
)
"""Keys without which a file cannot describe an MF 6.1 tyre (there is no sensible default)."""

SUPPORTED_FITTYP: tuple[int, ...] = (61,)
"""MF versions evaluated. 62 (MF 6.2 vertical model) and 5.2 (FITTYP 6/21/52) are refused clearly."""

_INF = math.inf
_DEFAULTS: dict[str, float] = {
    "VXLOW": 1.0,
    "Q_RE0": 1.0,
    "PRESMIN": -_INF,
    "PRESMAX": _INF,
    "FZMIN": 0.0,
    "FZMAX": _INF,
    "KPUMIN": -_INF,
    "KPUMAX": _INF,
    "ALPMIN": -_INF,
    "ALPMAX": _INF,
    "CAMMIN": -_INF,
    "CAMMAX": _INF,
    "PDXP1": 0.4,
    "PKYP1": 1.0,
    "PDYP1": 0.4,
    "PHYP1": 1.0,
    "PHYP2": 0.15,
    "PHYP4": -4.0,
    "PECP1": 0.5,
    "QDTP1": 10.0,
    "QCRP1": 0.2,
    "QCRP2": 0.1,
    "QBRP1": 0.1,
    "QDRP1": 1.0,
}
for _k in SECTIONS["SCALING_COEFFICIENTS"]:
    _DEFAULTS[_k] = 1.0

KEY_SECTION: dict[str, str] = {k: s for s, keys in SECTIONS.items() for k in keys}

_OPEN_RANGES = frozenset(k for k, v in _DEFAULTS.items() if math.isinf(v))
"""Validity-range limits: the only coefficients that may be infinite (an open range)."""


@dataclass(frozen=True)
class TyreParameters:
    """A complete, validated MF 6.1 coefficient set (SI units, as in the file's ``[UNITS]``).

    ``values`` maps every key of :data:`SECTIONS` (and any extra numeric key of the file) to a float;
    ``tyreside`` is the file's ``TYRESIDE`` (informative only: MF 6.1 coefficients are side-specific).
    """

    values: Mapping[str, float]
    tyreside: str = "LEFT"
    source: str | None = None
    tir: TirFile | None = field(default=None, compare=False, repr=False)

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
        return TyreParameters(MappingProxyType(new), self.tyreside, self.source, self.tir)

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
            tir.set(key, value, KEY_SECTION.get(key, "UNKNOWN"))
        return tir


def parameters_from_tir(tir: TirFile) -> TyreParameters:
    """Validate ``tir`` and complete it with defaults. Raises :class:`TirError` naming key and line."""
    entries = tir.entries()
    for key in MANDATORY:
        e = entries.get(key)
        if e is None or e.value is None:
            raise TirError(
                "mandatory MF 6.1 coefficient missing or blank",
                key=key,
                line=None if e is None else e.line,
                path=tir.path,
            )
    values: dict[str, float] = {}
    for key, e in entries.items():
        if isinstance(e.value, str):
            if key in KEY_SECTION:
                raise TirError(
                    f"expected a number, found string {e.value!r}", key=key, line=e.line, path=tir.path
                )
            continue
        if e.value is None:
            continue
        number = float(e.value)
        # A NaN (or an infinite coefficient) would pass the sign checks below and make every force
        # NaN; only the validity-range limits, whose defaults are open (+-inf), may be infinite.
        if key in KEY_SECTION and (math.isnan(number) or (math.isinf(number) and key not in _OPEN_RANGES)):
            raise TirError(f"must be a finite number, got {number:g}", key=key, line=e.line, path=tir.path)
        values[key] = number
    for key in KEY_SECTION:
        if key not in values:
            values[key] = _DEFAULTS.get(key, 0.0)
    if "INFLPRES" not in entries or entries["INFLPRES"].value is None:
        values["INFLPRES"] = values["NOMPRES"]
    fit = values["FITTYP"]
    e_fit = entries["FITTYP"]
    if fit in (6.0, 21.0, 52.0):
        raise TirError(
            f"FITTYP = {fit:g} is Magic Formula 5.2, which this model does not evaluate "
            "(its Fy camber, My and relaxation equations differ); convert the file to MF 6.1",
            key="FITTYP",
            line=e_fit.line,
            path=tir.path,
        )
    if fit == 62.0:
        raise TirError(
            "FITTYP = 62 (MF 6.2) is not supported: its loaded-radius model needs "
            "Q_CAM1..3/Q_FYS1..3; use an MF 6.1 file (FITTYP = 61)",
            key="FITTYP",
            line=e_fit.line,
            path=tir.path,
        )
    if fit not in SUPPORTED_FITTYP:
        raise TirError(
            f"unknown Magic Formula version FITTYP = {fit:g} (supported: 61)",
            key="FITTYP",
            line=e_fit.line,
            path=tir.path,
        )
    for key in ("UNLOADED_RADIUS", "FNOMIN", "NOMPRES", "LONGVL", "VERTICAL_STIFFNESS"):
        if not values[key] > 0:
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
    side = tir.get("TYRESIDE", "LEFT")
    return TyreParameters(MappingProxyType(values), str(side).upper(), tir.path, tir)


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
