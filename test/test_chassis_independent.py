"""Corner loads against an independent truth: TUMFTM's rigid-car wheel-load formula, with margin.

The TUMFTM laptime-simulation F1 car (``test/data/vehicle_tumftm_f1.yaml``) on TUMFTM racetrack-database's
Shanghai racing line, two laps, seed 0, the same runs as ``bench/bench_independent_loads.py`` (loaded from
there so that the test measures what the bench prints). Fused corner-load RMSE on 0.25 s averages, % of
the static corner load, worst corner. Measured (2 laps, seed 0): 1.02 % with the calibration given
(target 3 %, margin 1.98 points), 2.62 % with no standstill and no calibration (target 5 %, margin 2.38
points); asserted at 80 % of the targets.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
MARGIN = 0.8


def _bench() -> ModuleType:
    spec = importlib.util.spec_from_file_location("bench_independent_loads",
                                                  ROOT / "bench" / "bench_independent_loads.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


BENCH = _bench()


@pytest.fixture(scope="module")
def cases() -> list[Any]:
    return list(BENCH.cases(laps=2, seed=0))


def test_calibration_given_within_target(cases: list[Any]) -> None:
    c = cases[0]
    assert c.offset_source == "given"
    assert max(c.fused_pct) <= MARGIN * BENCH.TARGET_CALIBRATED_PCT, c.fused_pct


def test_no_standstill_no_calibration_within_target(cases: list[Any]) -> None:
    c = cases[1]
    assert c.offset_source == "aero_fit"
    assert max(c.fused_pct) <= MARGIN * BENCH.TARGET_FITTED_PCT, c.fused_pct


def test_truth_is_not_the_simulators_own(cases: list[Any]) -> None:
    # the formula's loads differ from the simulator's ride-model loads (measured 2.3-2.6 %: ride and
    # wheel dynamics, road roughness, sprung and unsprung masses): the truth is not the simulator's again
    assert min(cases[0].sim_truth_pct) > 1.0


def test_fitted_aero_near_the_formula_car(cases: list[Any]) -> None:
    fit = cases[1].result.chassis.potentiometer.aero_fit
    assert fit is not None
    assert abs(fit.cza_m2 / 4.88 - 1.0) < 0.05
    assert abs(fit.balance_front - 2.20 / 4.88) < 0.015
    assert np.isfinite(fit.cza_std_m2)
