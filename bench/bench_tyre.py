"""Benchmark of the MF 6.1 tyre: combined-slip evaluations/s and inversions/s on one core.

Run: ``python bench/bench_tyre.py [path/to.tir]`` (default: the shared MF 6.1 sample file). Prints figures
next to the reference implementation's rate (MFeval 4.3.1 under Octave: about 320,000 combined
evaluations/s on this machine). Thread pools are pinned to one thread before numpy is imported.
Inversions are timed with the default method ("newton": closed form for pure slip, safeguarded Newton
under combined slip) next to the scan method (``method="scan"``, timed on at most 100,000 points
because it is slow); "x" is the speed-up. The machine is shared: compare rates within one run.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing

from suspension_analysis.tyre import load_tir  # noqa: E402
from suspension_analysis.tyre.inverse import (  # noqa: E402
    inverse_combined,
    inverse_lateral,
    inverse_longitudinal,
)

REFERENCE_RATE = 320_000.0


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

    combined.forces_jacobian = counted  # a counting wrapper for this call only
    try:
        fn(*args)
    finally:
        combined.forces_jacobian = kernel
    return count


def main() -> None:
    shared = Path(
        os.environ.get("SUSPENSION_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data")
    )
    tir = Path(sys.argv[1]) if len(sys.argv) > 1 else shared / "tyre" / "MagicFormula61_Parameters.tir"
    model = load_tir(tir)
    rng = np.random.default_rng(0)
    print(f"tyre: {tir}")
    print(f"reference (MFeval 4.3.1, Octave, combined slip): ~{REFERENCE_RATE:,.0f} evaluations/s")
    for n in (100_000, 1_000_000):
        fz = rng.uniform(2000, 10000, n)
        kappa = rng.uniform(-0.15, 0.15, n)
        alpha = rng.uniform(-0.15, 0.15, n)
        gamma = rng.uniform(-0.05, 0.05, n)
        vx = rng.uniform(10, 80, n)
        t_fast = _best(3, model.fx_fy, fz, kappa, alpha, gamma, vx=vx)
        t_full = _best(1, model.steady_state, fz, kappa, alpha, gamma, vx=vx)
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
        print(
            f"N = {n:>9,d}: combined Fx,Fy (fx_fy)      {n / t_fast:>12,.0f} /s  "
            f"({n / t_fast / REFERENCE_RATE:5.1f} x reference)"
        )
        print(f"              full steady state (30 outputs) {n / t_full:>12,.0f} /s")
        print(
            f"              lateral inversions             {n / t_inv:>12,.0f} /s  "
            f"(scan method {scan_lat:>9,.0f} /s, {n / t_inv / scan_lat:5.1f} x)"
        )
        print(f"              longitudinal inversions        {n / t_lon:>12,.0f} /s")
        print(f"              lateral inversions, kappa != 0 {n / t_ck:>12,.0f} /s")
        print(
            f"              combined inversions            {n / t_comb:>12,.0f} /s  "
            f"(scan method {scan_comb:>9,.0f} /s, {n / t_comb / scan_comb:5.1f} x)"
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
