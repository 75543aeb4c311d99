"""Benchmark of the tyre model on one core: full MFeval output, forces alone, and the inverses.

Run: ``python bench/bench_tyre.py [--mfeval DIR] [path/to.tir]`` (default: the shared MF 6.1 sample file).
``DIR`` (or the environment variable ``MFEVAL_DIR``) is a folder holding MFeval 4.3.1's ``+mfeval`` package;
with it and GNU Octave (``octave-cli``) on the path, MFeval is timed in the same run on the same 200,000
rows (one batch ``fullSteadyState`` call, best of two, Octave start-up and file reading excluded; see
``scripts/mfeval_rate.m``), and every rate is printed next to it. Without them the MFeval column is left out.

Printed: start-up (importing the tyre package, reading the file, the first one-row call); the full output
(``mfeval(model, inputs, 111)``, all 30 columns) and the forces alone (``fx_fy``) in rows/s; the lateral,
longitudinal and combined inverses (default method "newton" next to ``method="scan"``, timed on at most
100,000 points because it is slow). Targets: full output >= 3 M rows/s, lateral inverse >= 2 M/s, combined
>= 1 M/s. Thread pools are pinned to one thread before numpy is imported. The machine is shared: compare
rates within one run.
"""

from __future__ import annotations

import os
import time

_T_START = time.perf_counter()
for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import re  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout without installing

_T_IMPORT = time.perf_counter()
from suspension_analysis.tyre import load_tir, mfeval  # noqa: E402
from suspension_analysis.tyre.inverse import (  # noqa: E402
    inverse_combined,
    inverse_lateral,
    inverse_longitudinal,
)

_IMPORT_S = time.perf_counter() - _T_IMPORT

TARGETS = {"full": 3e6, "lateral": 2e6, "combined": 1e6}
MFEVAL_ROWS = 200_000


def _best(repeats: int, fn: Callable[..., object], *args: object, **kwargs: object) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(*args, **kwargs)
        best = min(best, time.perf_counter() - t0)
    return best


def _evaluations(fn: Callable[..., object], *args: object) -> int:
    """Points passed through the combined-slip solver's force + Jacobian kernel
    (:func:`suspension_analysis.tyre.kernel.forces_jacobian`, as :mod:`suspension_analysis.tyre.combined` calls it)
    by one call."""
    from suspension_analysis.tyre import combined

    kernel = combined.forces_jacobian
    count = 0

    def counted(*a: Any) -> Any:
        nonlocal count
        count += int(np.size(a[2]))
        return kernel(*a)

    combined.forces_jacobian = counted  # type: ignore[assignment]  # a counting wrapper for this call only
    try:
        fn(*args)
    finally:
        combined.forces_jacobian = kernel
    return count


def _inputs(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` rows ``Fz, kappa, alpha, gamma, phit, Vx, P`` (P = 0: the file's INFLPRES)."""
    return np.column_stack(
        [
            rng.uniform(2000, 10000, n),
            rng.uniform(-0.15, 0.15, n),
            rng.uniform(-0.15, 0.15, n),
            rng.uniform(-0.05, 0.05, n),
            np.zeros(n),
            rng.uniform(10, 80, n),
            np.zeros(n),
        ]
    )


def mfeval_rate(mfeval_dir: Path | None, tir: Path, inputs: np.ndarray, use_mode: int = 111) -> float | None:
    """MFeval's full-output rate (rows/s) on ``inputs`` under Octave, or None without Octave or MFeval."""
    if mfeval_dir is None or shutil.which("octave-cli") is None or not (mfeval_dir / "+mfeval").is_dir():
        return None
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "inputs.csv"
        np.savetxt(csv, inputs, delimiter=",", header="Fz,kappa,alpha,gamma,phit,Vx,P", comments="", fmt="%.17g")
        call = f"addpath('{ROOT / 'scripts'}'); mfeval_rate('{mfeval_dir}', '{tir}', '{csv}', {use_mode})"
        run = subprocess.run(["octave-cli", "--norc", "--eval", call], capture_output=True, text=True, check=False)
    m = re.search(r"mfeval_rows_per_s=([0-9.eE+-]+)", run.stdout)
    return float(m.group(1)) if m else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("tir", nargs="?", type=Path)
    ap.add_argument("--mfeval", type=Path, default=os.environ.get("MFEVAL_DIR"), help="folder holding +mfeval")
    args = ap.parse_args()
    shared = Path(os.environ.get("SUSPENSION_SHARED_DATA", ROOT.parent / "shared" / "data"))
    tir = args.tir or shared / "tyre" / "MagicFormula61_Parameters.tir"
    t0 = time.perf_counter()
    model = load_tir(tir)
    t_load = time.perf_counter() - t0
    t0 = time.perf_counter()
    mfeval(model, np.array([[4000.0, 0.05, 0.05, 0.0, 0.0, 20.0, 0.0]]), 111)
    t_first = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    print(f"tyre: {tir}")
    print(
        f"start-up: interpreter to imports {(_T_IMPORT - _T_START) * 1e3:.0f} ms, import tyre package "
        f"{_IMPORT_S * 1e3:.0f} ms, read .tir {t_load * 1e3:.1f} ms, first one-row mfeval call {t_first * 1e3:.1f} ms"
    )
    x_ref = _inputs(rng, MFEVAL_ROWS)
    ref = mfeval_rate(args.mfeval, tir, x_ref)
    if ref is None:
        print("MFeval 4.3.1 (Octave): not measured (needs octave-cli and --mfeval DIR / MFEVAL_DIR)")
    else:
        print(f"MFeval 4.3.1 (Octave), full output, {MFEVAL_ROWS:,d} rows in one call: {ref:>12,.0f} rows/s")

    def target(rate: float, name: str) -> str:
        return f"  [target {TARGETS[name] / 1e6:.0f} M/s: {'met' if rate >= TARGETS[name] else 'NOT met'}]"

    def vs(rate: float, name: str | None = None) -> str:
        text = f" ({rate / ref:5.1f} x MFeval's full output)" if ref else ""
        return text + (target(rate, name) if name is not None else "")

    t_full_ref = _best(3, mfeval, model, x_ref, 111)
    print(f"N = {MFEVAL_ROWS:>9,d}: full output mfeval (30 columns) {MFEVAL_ROWS / t_full_ref:>12,.0f} rows/s" + vs(
        MFEVAL_ROWS / t_full_ref, "full"
    ))
    for n in (100_000, 1_000_000):
        x = _inputs(rng, n)
        fz, kappa, alpha, gamma, vx = x[:, 0], x[:, 1], x[:, 2], x[:, 3], x[:, 5]
        t_full = _best(3, mfeval, model, x, 111)
        t_fast = _best(3, model.fx_fy, fz, kappa, alpha, gamma, vx=vx)
        t_steady = _best(1, model.steady_state, fz, kappa, alpha, gamma, vx=vx)
        fy = model.fx_fy(fz, 0.0, rng.uniform(-0.08, 0.08, n), gamma, vx=vx)[1]
        t_inv = _best(3, inverse_lateral, model, fy, fz, gamma, vx)
        fx = model.fx_fy(fz, rng.uniform(-0.08, 0.08, n), 0.0, gamma, vx=vx)[0]
        t_lon = _best(3, inverse_longitudinal, model, fx, fz, gamma, vx)
        t_ck = _best(1, inverse_lateral, model, fy, fz, gamma, vx, None, 0.2 * kappa)
        fx2, fy2 = model.fx_fy(fz, kappa * 0.2, alpha * 0.4, gamma, vx=vx)
        t_comb = _best(3, inverse_combined, model, fx2, fy2, fz, gamma, vx)
        m = min(n, 100_000)
        t_inv_scan = _best(1, inverse_lateral, model, fy[:m], fz[:m], gamma[:m], vx[:m], method="scan")
        t_comb_scan = _best(
            1, inverse_combined, model, fx2[:m], fy2[:m], fz[:m], gamma[:m], vx[:m], method="scan"
        )
        scan_lat, scan_comb = m / t_inv_scan, m / t_comb_scan
        print(f"N = {n:>9,d}: full output mfeval (30 columns) {n / t_full:>12,.0f} rows/s" + vs(n / t_full, "full"))
        print(f"              forces alone (fx_fy)           {n / t_fast:>12,.0f} rows/s" + vs(n / t_fast))
        print(f"              steady_state (named outputs)   {n / t_steady:>12,.0f} rows/s")
        print(
            f"              lateral inversions             {n / t_inv:>12,.0f} /s  "
            f"(scan method {scan_lat:>9,.0f} /s, {n / t_inv / scan_lat:5.1f} x)" + target(n / t_inv, "lateral")
        )
        print(f"              longitudinal inversions        {n / t_lon:>12,.0f} /s")
        print(f"              lateral inversions, kappa != 0 {n / t_ck:>12,.0f} /s")
        print(
            f"              combined inversions            {n / t_comb:>12,.0f} /s  "
            f"(scan method {scan_comb:>9,.0f} /s, {n / t_comb / scan_comb:5.1f} x)" + target(n / t_comb, "combined")
        )
        # targets beyond the envelope (2x the force of a combined slip pair): the envelope solver
        fx3, fy3 = model.fx_fy(fz, kappa * 0.5, alpha * 0.5, gamma, vx=vx)
        fx3, fy3 = 2.0 * fx3, 2.0 * fy3
        t_sat = _best(3, inverse_combined, model, fx3, fy3, fz, gamma, vx)
        evals = _evaluations(inverse_combined, model, fx3, fy3, fz, gamma, vx)
        n_sat = int(np.count_nonzero(inverse_combined(model, fx3, fy3, fz, gamma, vx).saturated))
        print(
            f"              combined, beyond the envelope  {n / t_sat:>12,.0f} /s  "
            f"({n_sat / n:.0%} saturated; {evals / n:.1f} force+Jacobian evaluations per point)"
        )


if __name__ == "__main__":
    main()
