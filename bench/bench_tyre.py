"""Benchmark of the MF 6.1 tyre: combined-slip evaluations/s and inversions/s on one core.

Run: ``python bench/bench_tyre.py [path/to.tir]`` (default: the shared MF 6.1 sample file). Prints figures
next to the reference implementation's rate (MFeval 4.3.1 under Octave: about 320,000 combined
evaluations/s on this machine). Thread pools are pinned to one thread before numpy is imported.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing

from suspension_analysis.tyre import load_tir  # noqa: E402
from suspension_analysis.tyre.inverse import inverse_combined, inverse_lateral  # noqa: E402

REFERENCE_RATE = 320_000.0


def _best(repeats: int, fn: Callable[..., object], *args: object, **kwargs: object) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(*args, **kwargs)
        best = min(best, time.perf_counter() - t0)
    return best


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
        t_inv = _best(1, inverse_lateral, model, fy, fz, gamma, vx)
        m = min(n, 100_000)
        fx2, fy2 = model.fx_fy(fz[:m], kappa[:m] * 0.2, alpha[:m] * 0.4, gamma[:m], vx=vx[:m])
        t_comb = _best(1, inverse_combined, model, fx2, fy2, fz[:m], gamma[:m], vx[:m])
        print(
            f"N = {n:>9,d}: combined Fx,Fy (fx_fy)      {n / t_fast:>12,.0f} /s  "
            f"({n / t_fast / REFERENCE_RATE:5.1f} x reference)"
        )
        print(f"              full steady state (30 outputs) {n / t_full:>12,.0f} /s")
        print(f"              lateral inversions             {n / t_inv:>12,.0f} /s")
        print(f"              combined inversions (N={m:,})  {m / t_comb:>12,.0f} /s")


if __name__ == "__main__":
    main()
