"""Make the MFeval reference tables under ``test/data/`` (needs GNU Octave and a copy of MFeval 4.3.1).

Usage::

    python scripts/make_mfeval_tables.py --mfeval /path/to/MFeval --tir62 /path/to/MagicFormula62_Parameters.tir

``--mfeval`` is the folder holding MFeval's ``+mfeval`` package (not part of this project; see
``test/data/PROVENANCE.md`` for the version used). Writes, for each table, ``<name>_inputs.csv`` (the exact
inputs, ``Fz,kappa,alpha,gamma,phit,Vx,P``) and ``<name>.csv`` (MFeval's 30 columns in shortest round-trip
form), each row evaluated in its own MFeval call by ``scripts/mfeval_reference.m``. Tables:

- ``mfeval_blank_mode{111,121,211,112}``: the shared ``MagicFormula61_Parameters.tir`` with the values of
  VERTICAL_STIFFNESS, BREFF, DREFF, FREFF, FZMIN and FZMAX removed (:func:`blank_copy`; the tests make the
  same copy);
- ``mfeval_mf62_mode{111,121,211,112}``: an MF 6.2 file (FITTYP = 62), copied to ``test/data/``;
- ``mfeval_mf52_mode{111,121,211,112}``: an MF 5.2 file (FITTYP = 6), copied to ``test/data/``.

Octave is never needed by the tests: they read only the committed tables.
"""

from __future__ import annotations

import argparse
import math
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BLANKED = ("VERTICAL_STIFFNESS", "BREFF", "DREFF", "FREFF", "FZMIN", "FZMAX")
MODES = (111, 121, 211, 112)


def blank_copy(text: str, keys: tuple[str, ...] = BLANKED) -> str:
    """``text`` with the value of each of ``keys`` removed (``KEY = `` then the comment; line ends kept)."""
    for key in keys:
        text, n = re.subn(rf"^({key}\s*=\s*)[^\s$!]+", r"\1", text, flags=re.M)
        if n != 1:
            raise ValueError(f"{key} found {n} times")
    return text


def draw_inputs(rng: np.random.Generator, n: int, fz_max: float, p_nom: float, turn_slip: bool) -> np.ndarray:
    """``n`` rows ``Fz,kappa,alpha,gamma,phit,Vx,P``: loads 0..1.6 FZMAX (some above it and below 150 N),
    slips inside the usual ranges, camber +-0.1 rad, 5-40 m/s, pressure 0.8-1.2 NOMPRES (5 % of rows 0:
    the file's INFLPRES)."""
    fz = rng.uniform(0.0, 1.6 * fz_max, n)
    fz[: n // 20] = rng.uniform(0.0, 150.0, n // 20)
    kappa = rng.uniform(-0.3, 0.3, n)
    alpha = rng.uniform(-0.3, 0.3, n)
    gamma = rng.uniform(-0.1, 0.1, n)
    phit = rng.uniform(-0.05, 0.05, n) if turn_slip else np.zeros(n)
    vx = rng.uniform(5.0, 40.0, n)
    p = rng.uniform(0.8, 1.2, n) * p_nom
    p[rng.random(n) < 0.05] = 0.0
    return np.column_stack([fz, kappa, alpha, gamma, phit, vx, p])


def _shortest(cell: str) -> str:
    v = float(cell)
    if math.isnan(v):
        return "NaN"
    if math.isinf(v):
        return "Inf" if v > 0 else "-Inf"
    return repr(v)


def run_table(mfeval: Path, tir: Path, inputs: np.ndarray, mode: int, out: Path) -> None:
    """Write ``out``_inputs.csv, call Octave on it, write ``out``.csv in shortest round-trip form."""
    inputs_csv = out.with_name(out.name + "_inputs.csv")
    with inputs_csv.open("w") as f:
        f.write("Fz,kappa,alpha,gamma,phit,Vx,P\n")
        for row in inputs:
            f.write(",".join(repr(float(x)) for x in row) + "\n")
    with tempfile.TemporaryDirectory() as tmp:
        raw = Path(tmp) / "out.csv"
        call = (
            f"addpath('{ROOT / 'scripts'}'); "
            f"mfeval_reference('{mfeval}', '{tir}', '{inputs_csv}', {mode}, '{raw}')"
        )
        subprocess.run(["octave-cli", "--norc", "--eval", call], check=True)
        lines = raw.read_text().splitlines()
    with out.with_name(out.name + ".csv").open("w") as f:
        f.write(lines[0] + "\n")
        for line in lines[1:]:
            f.write(",".join(_shortest(c) for c in line.split(",")) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mfeval", type=Path, required=True, help="folder holding MFeval's +mfeval package")
    shared = ROOT.parent / "shared" / "data" / "tyre"
    ap.add_argument("--mf61", type=Path, default=shared / "MagicFormula61_Parameters.tir")
    ap.add_argument("--tir62", type=Path, help="an MF 6.2 .tir file (copied to test/data/)")
    ap.add_argument("--tir52", type=Path, help="an MF 5.2 .tir file (copied to test/data/)")
    ap.add_argument("--out", type=Path, default=ROOT / "test" / "data")
    ap.add_argument("--rows", type=int, default=200)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(20261224)
    rng52 = np.random.default_rng(20261225)  # its own generator: the other tables stay as they are
    with tempfile.TemporaryDirectory() as tmp:
        blank = Path(tmp) / "blank.tir"
        blank.write_bytes(blank_copy(args.mf61.read_bytes().decode("latin-1")).encode("latin-1"))
        for mode in MODES:
            x = draw_inputs(rng, args.rows, 18000.0, 260000.0, mode % 10 == 2)
            run_table(args.mfeval, blank, x, mode, args.out / f"mfeval_blank_mode{mode}")
    if args.tir62 is not None:
        tir62 = args.out / "MagicFormula62_Parameters.tir"
        if args.tir62.resolve() != tir62.resolve():
            shutil.copyfile(args.tir62, tir62)
        for mode in MODES:
            x = draw_inputs(rng, args.rows, 18000.0, 260000.0, mode % 10 == 2)
            run_table(args.mfeval, tir62, x, mode, args.out / f"mfeval_mf62_mode{mode}")
    if args.tir52 is not None:
        tir52 = args.out / "MagicFormula52_Parameters.tir"
        if args.tir52.resolve() != tir52.resolve():
            shutil.copyfile(args.tir52, tir52)
        for mode in MODES:
            x = draw_inputs(rng52, args.rows, 20469.8, 220000.0, mode % 10 == 2)
            run_table(args.mfeval, tir52, x, mode, args.out / f"mfeval_mf52_mode{mode}")


if __name__ == "__main__":
    main()
