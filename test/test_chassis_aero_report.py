"""Aero from the potentiometers in summary.json and the report, on the simulator without a standstill:
the fitted CzA next to the vehicle file's, a 3-sigma warning when the file's CzA is wrong, and none when
it is right."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from suspension_analysis.chassis.vehicle import Vehicle, load_vehicle
from suspension_analysis.report.analysis import SessionAnalysis, analyse_session
from suspension_analysis.report.outputs import summary_dict
from suspension_analysis.sim.session import SessionConfig, simulate_session
from suspension_analysis.tyre.model import load_tir


@pytest.fixture(scope="module")
def sim() -> object:
    return simulate_session(load_vehicle(), SessionConfig(laps=1, seed=5, pre_roll_s=0.0))


def _analyse(sim: object, vehicle: Vehicle) -> SessionAnalysis:
    tf, tr = load_tir(vehicle.tyres.tir_files[0]), load_tir(vehicle.tyres.tir_files[1])
    paths = (Path(vehicle.tyres.tir_files[0]), Path(vehicle.tyres.tir_files[1]))
    return analyse_session(sim.session, Path("sim.mcap"), vehicle, tf, tr, paths)  # type: ignore[attr-defined]


def test_right_vehicle_file_no_warning(sim: object) -> None:
    veh = load_vehicle()
    a = _analyse(sim, veh)
    s = summary_dict(a)
    fit = s["aero_fit"]
    assert fit is not None
    assert fit["cza_m2"]["vehicle_file"] == pytest.approx(5.8)
    assert abs(fit["cza_m2"]["fit"] / 5.8 - 1.0) < 0.05
    assert abs(fit["balance_front"]["fit"] - 0.47) < 0.015
    assert fit["identified"]["drag_height"] is False
    assert not any("aero from the potentiometers" in w for w in s["warnings"])
    assert s["session"]["potentiometer_offset_source"] == "aero_fit"


def test_wrong_cza_in_the_vehicle_file_is_found_and_warned(sim: object) -> None:
    """The file says 30 % more downforce than the simulated car makes: the fit finds the car's within
    5 %, and summary.json warns."""
    veh = load_vehicle()
    wrong = replace(veh, aero=replace(veh.aero, cza_m2=np.asarray(veh.aero.cza_m2) * 1.3))
    s = summary_dict(_analyse(sim, wrong))
    fit = s["aero_fit"]
    assert abs(fit["cza_m2"]["fit"] / 5.8 - 1.0) < 0.05
    assert any(w.startswith("aero from the potentiometers: cza_m2") for w in s["warnings"])
