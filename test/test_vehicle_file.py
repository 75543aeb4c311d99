"""Vehicle file loading and validation (suspension_analysis.chassis.vehicle)."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from suspension_analysis.chassis.errors import VehicleFileError
from suspension_analysis.chassis.vehicle import (
    STANDARD_GRAVITY,
    default_vehicle_path,
    is_unset,
    load_vehicle,
    resolve_vehicle,
    vehicle_from_dict,
    vehicle_setup,
)
from suspension_analysis.config_paths import CONFIG_ENV_VAR, config_dir
from suspension_analysis.errors import SuspensionAnalysisError


@pytest.fixture(scope="module")
def raw() -> dict[str, Any]:
    data = yaml.safe_load(default_vehicle_path().read_text())
    assert isinstance(data, dict)
    return data


def _load(data: dict[str, Any]) -> Any:
    return vehicle_from_dict(data, source="test.yaml", folder=Path("/tmp"))


def test_bundled_file_has_study_figures() -> None:
    v = load_vehicle()
    assert v.mass.total_kg == 955.5
    np.testing.assert_allclose(v.mass.axle_kg, [506.41, 449.08])
    np.testing.assert_allclose(v.mass.sprung_kg, [434.41, 373.08])
    np.testing.assert_allclose(v.mass.unsprung_corner_kg(), [36, 36, 38, 38])
    np.testing.assert_allclose(np.diag(v.mass.inertia_kgm2), [168, 990, 1140])
    np.testing.assert_allclose(v.geometry.corners_m[0], [1.4110, 0.5172, -0.3249])
    np.testing.assert_allclose(v.geometry.corners_m[3], [-1.6140, -0.4940, -0.3449])
    np.testing.assert_allclose(v.geometry.ride_height_points_m[2], [-1.314, 0.070, -0.2895])
    np.testing.assert_allclose(v.tyres.pressure_pa, 185e3)
    assert v.geometry.corners_m.shape == (4, 3) and v.geometry.gps_lever_arm_m.shape == (3,)
    # .tir resolved relative to the YAML's folder
    assert v.tyres.tir_files[0] == (default_vehicle_path().parent / "lmp1_tyre.tir").resolve()


def test_bundled_file_meets_design_targets() -> None:
    v = load_vehicle()
    f = v.ride_frequency_hz()
    assert np.all((f >= 3.0) & (f <= 5.0))
    weight = v.mass.total_kg * STANDARD_GRAVITY
    # top speed from power = drag power: v^3 = 2 P / (rho CdA)
    vmax = (2 * v.drivetrain.max_power_w / (v.aero.air_density_kg_per_m3 * v.aero.cda_m2)) ** (1 / 3)
    ratio = v.aero.downforce_n(vmax).sum() / weight
    assert 2.5 < ratio < 3.5


def test_static_loads_balance_weight_and_moments() -> None:
    v = load_vehicle()
    fz = v.static_corner_loads_n(9.81)
    c = v.geometry.corners_m
    assert fz.sum() == pytest.approx(v.mass.total_kg * 9.81, rel=1e-12)
    assert np.dot(fz, c[:, 0]) == pytest.approx(0.0, abs=1e-9)  # pitch moment about the CoG
    assert np.dot(fz, c[:, 1]) == pytest.approx(0.0, abs=1e-9)  # roll moment about the CoG


def test_roll_share_series_with_tyres() -> None:
    v = load_vehicle()
    ks = v.suspension.roll_stiffness_n_m_per_rad
    assert v.roll_stiffness_share_front(include_tyres=False) == pytest.approx(ks[0] / ks.sum())
    kt = v.tyre_roll_stiffness_n_m_per_rad()
    keff = 1 / (1 / ks + 1 / kt)
    assert v.roll_stiffness_share_front() == pytest.approx(keff[0] / keff.sum())
    bar = v.anti_roll_bar_rate_n_per_m()
    t = v.geometry.track_m
    kw = v.suspension.wheel_rate_n_per_m[[0, 2]]
    np.testing.assert_allclose(kw * t**2 / 2 + bar * t**2, ks)


def test_axle_form_equals_corner_form(raw: dict[str, Any]) -> None:
    d = copy.deepcopy(raw)
    d["suspension"]["wheel_rate_n_per_m"] = {"front_left": 350000.0, "front_right": 350000.0,
                                             "rear_left": 210000.0, "rear_right": 210000.0}
    np.testing.assert_array_equal(_load(d).suspension.wheel_rate_n_per_m,
                                  _load(raw).suspension.wheel_rate_n_per_m)


def test_total_and_balance_form(raw: dict[str, Any]) -> None:
    d = copy.deepcopy(raw)
    del d["aero"]["cza_m2"], d["aero"]["balance_front"]
    d["aero"]["cza_front_m2"] = 2.0
    d["aero"]["cza_rear_m2"] = 3.0
    a = _load(d).aero
    assert a.balance_front == pytest.approx(0.4)
    np.testing.assert_allclose(a.downforce_n([10.0]), [[0.5 * 1.2 * 100 * 2.0, 0.5 * 1.2 * 100 * 3.0]])


def test_aero_map_interpolates(raw: dict[str, Any]) -> None:
    d = copy.deepcopy(raw)
    d["aero"]["ride_height_map"] = {"front_ride_height_m": [-0.01, 0.01], "rear_ride_height_m": [-0.01, 0.01],
                                    "cza_front_m2": [[3.0, 3.0], [2.0, 2.0]],
                                    "cza_rear_m2": [[3.0, 4.0], [3.0, 4.0]]}
    a = _load(d).aero
    out = a.downforce_n([10.0, 10.0], rh_front_m=[0.0, 1.0], rh_rear_m=[0.0, 0.0]) / 60.0
    np.testing.assert_allclose(out, [[2.5, 3.5], [2.0, 3.5]])


def _set(d: dict[str, Any], dotted: str, value: Any) -> None:
    keys = dotted.split(".")
    for k in keys[:-1]:
        d = d[k]
    if value is _DELETE:
        del d[keys[-1]]
    else:
        d[keys[-1]] = value


_DELETE = object()


@pytest.mark.parametrize(("dotted", "value", "expect"), [
    ("mass.total_kg", _DELETE, "mass.total_kg: missing key"),
    ("mass", _DELETE, "mass: missing section"),
    ("mass.total_kg", "heavy", "mass.total_kg: must be a number"),
    ("mass.total_kg", True, "mass.total_kg: must be a number"),
    ("mass.total_kg", -955.5, "mass.total_kg: must be > 0"),
    ("mass.total_kg", 1200.0, "mass.front_axle_kg: front + rear axle mass"),
    ("mass.unsprung_rear_kg", 10.0, "mass.sprung_rear_kg: sprung + unsprung"),
    ("mass.inertia_kgm2", [[1, 0, 0], [0, 1, 0]], "mass.inertia_kgm2: must be a 3x3"),
    ("mass.inertia_kgm2", [[168, 5, 0], [0, 990, 0], [0, 0, 1140]], "must be symmetric"),
    ("mass.inertia_kgm2", [[-1, 0, 0], [0, 990, 0], [0, 0, 1140]], "positive definite"),
    ("mass.inertia_kgm2", [[100, 0, 0], [0, 100, 0], [0, 0, 1140]], "I1 <= I2 + I3"),
    ("mass.totl_kg", 1.0, "mass: unknown key(s) totl_kg"),
    ("geometry.corners_m.front_left", _DELETE, "geometry.corners_m.front_left: missing key"),
    ("geometry.corners_m.front_left", [1.4, 0.5], "geometry.corners_m.front_left: must be a list of 3"),
    ("geometry.corners_m.rear_left", [1.0, 0.5, -0.3], "rear points x < 0"),
    ("geometry.corners_m.front_left", [1.4, -0.6, -0.3], "left points need larger y"),
    ("geometry.gps_lever_arm_m", _DELETE, "geometry.gps_lever_arm_m: missing key"),
    ("suspension.wheel_rate_n_per_m", {"front": 1.0}, "suspension.wheel_rate_n_per_m.rear: missing key"),
    ("suspension.wheel_rate_n_per_m", {"front": 0.0, "rear": 1.0}, "wheel_rate_n_per_m.front: must be > 0"),
    ("suspension.motion_ratio", {"front": 1.0, "middle": 1.0}, "unknown key(s) middle"),
    ("suspension.damping_n_s_per_m", 4000.0, "suspension.damping_n_s_per_m: must be a mapping"),
    ("suspension.roll_stiffness_n_m_per_rad", {"front": 1000.0, "rear": 230000.0}, "anti-roll bar cannot be"),
    ("suspension.static_camber_rad", {"front": -3.0, "rear": -2.0}, "static_camber_rad.front: must be >="),
    ("tyres.pressure_pa", {"front": -1.0, "rear": 1.0}, "tyres.pressure_pa.front: must be > 0"),
    ("tyres.tir_file.rear", _DELETE, "tyres.tir_file.rear: missing key"),
    ("aero.cda_m2", -1.0, "aero.cda_m2: must be >= 0"),
    ("aero.cza_front_m2", 3.0, "give either"),
    ("aero.balance_front", 1.5, "aero.balance_front: must be <= 1"),
    ("drivetrain.driven_axle", "middle", "drivetrain.driven_axle: must be one of front, rear, all"),
    ("drivetrain.driven_axle", "all", "drivetrain.drive_front_fraction: missing key"),
    ("drivetrain.brake_balance_front", 1.2, "brake_balance_front: must be <= 1"),
    ("sensors.gps_latency_s", float("nan"), "sensors.gps_latency_s: must be finite"),
    ("schema_version", 2, "schema_version: must be 1"),
    ("name", _DELETE, "name: missing key"),
])
def test_bad_values_name_the_key(raw: dict[str, Any], dotted: str, value: Any, expect: str) -> None:
    d = copy.deepcopy(raw)
    _set(d, dotted, value)
    with pytest.raises(VehicleFileError, match=None) as info:
        _load(d)
    assert expect in str(info.value)
    assert str(info.value).startswith("test.yaml: ")
    assert isinstance(info.value, SuspensionAnalysisError)


def test_not_a_mapping() -> None:
    with pytest.raises(VehicleFileError, match="must be a mapping"):
        _load([1, 2, 3])  # type: ignore[arg-type]


def test_file_errors(tmp_path: Path) -> None:
    with pytest.raises(VehicleFileError, match="cannot read vehicle file"):
        load_vehicle(tmp_path / "absent.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("mass: [1, 2\n")
    with pytest.raises(VehicleFileError, match="not valid YAML"):
        load_vehicle(bad)
    good = tmp_path / "v.yaml"
    good.write_text(default_vehicle_path().read_text())
    assert load_vehicle(good).tyres.tir_files[1] == (tmp_path / "lmp1_tyre.tir").resolve()
    with pytest.raises(VehicleFileError, match=r"tyres.tir_file.front: file not found"):
        load_vehicle(good, require_tir=True)


def test_config_dir_env_override(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CONFIG_ENV_VAR, str(tmp_path))
    assert config_dir() == tmp_path
    monkeypatch.delenv(CONFIG_ENV_VAR)
    assert (config_dir() / "vehicle_lmp1.yaml").is_file()


def test_resolution_unset_means_the_vehicle_file(tmp_path: Path, raw: dict[str, Any]) -> None:
    """One rule: unset (None, "", []) is the vehicle file's value, the vehicle file the bundled one;
    a value given is used as given, and checked."""
    unset_values: tuple[object, ...] = (None, "", [], ())
    given_values: tuple[object, ...] = (0.0, [0.0], "x", False)
    assert all(is_unset(v) for v in unset_values)
    assert not any(is_unset(v) for v in given_values)
    bundled = load_vehicle()
    for unset in (None, ""):
        setup = resolve_vehicle(unset, gps_lever_arm_m=unset, gps_latency_s=unset, tir_front=unset, tir_rear=unset)
        assert setup.vehicle.source == default_vehicle_path().resolve()
        assert setup.gps_lever_arm_m == tuple(bundled.geometry.gps_lever_arm_m)
        assert setup.gps_latency_s == bundled.sensors.gps_latency_s
        assert (setup.tir_front, setup.tir_rear) == bundled.tyres.tir_files
        assert setup.imu_lever_arm_m == tuple(bundled.geometry.imu_lever_arm_m)
    # another vehicle file: its own values
    data = copy.deepcopy(raw)
    data["geometry"]["gps_lever_arm_m"] = [0.1, -0.2, 0.9]
    data["sensors"]["gps_latency_s"] = 0.05
    data["tyres"]["tir_file"] = {"front": str(default_vehicle_path().parent / "lmp1_tyre.tir"), "rear": "other.tir"}
    other = tmp_path / "car.yaml"
    other.write_text(yaml.safe_dump(data))
    setup = resolve_vehicle(str(other))
    assert setup.gps_lever_arm_m == (0.1, -0.2, 0.9) and setup.gps_latency_s == 0.05
    assert setup.tir_rear == tmp_path / "other.tir"  # relative to the vehicle file's folder
    # explicit overrides, zeros included (a zero is a value, not "take it from the file")
    setup = vehicle_setup(bundled, gps_lever_arm_m=[0, 0, 0], gps_latency_s=0.0, tir_rear="/x/rear.tir")
    assert setup.gps_lever_arm_m == (0.0, 0.0, 0.0) and setup.gps_latency_s == 0.0
    assert setup.tir_rear == Path("/x/rear.tir") and setup.tir_front == bundled.tyres.tir_files[0]


@pytest.mark.parametrize(
    ("overrides", "needle"),
    [
        ({"gps_lever_arm_m": [0.0]}, "gps_lever_arm_m"),
        ({"gps_lever_arm_m": [0.0, 1.0, float("nan")]}, "gps_lever_arm_m"),
        ({"gps_lever_arm_m": "up"}, "gps_lever_arm_m"),
        ({"gps_latency_s": -1.0}, "gps_latency_s"),
        ({"gps_latency_s": "soon"}, "gps_latency_s"),
        ({"tir_front": 3}, "tir_front"),
    ],
)
def test_resolution_refuses_bad_overrides(overrides: dict[str, Any], needle: str) -> None:
    with pytest.raises(VehicleFileError, match=needle):
        resolve_vehicle(None, **overrides)
    with pytest.raises(VehicleFileError, match="vehicle_file"):
        resolve_vehicle(12)
