"""``bag_to_report`` end to end, run as a subprocess like a user would: outputs, contract, errors, browser.

The bag is the bundled sample (``bags/sample_lmp1``: the simulator's standing-start lap and flying lap of
the LMP1), so lap times, distance and duration have the simulator's truth as reference
(``truth_laps.json``). Bad bags are built here from the demo session.
"""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from suspension_analysis.io import TopicStream, read_bag, read_session, write_bag, write_input_bag
from suspension_analysis.io.contract import fix_stream, imu_stream
from suspension_analysis.report.demo import demo_session
from test.helpers.paths import ROOT, missing_data
from test.helpers.ros import node_env

# The data contract (../shared/docs/interfaces.md), written out here rather than imported from the code.
CORNERS = ("fl", "fr", "rl", "rr")
CONTRACT_COLUMNS = [
    "t_s",
    "x_m",
    "y_m",
    "z_m",
    "vx_mps",
    "vy_mps",
    "vz_mps",
    "speed_mps",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "ax_mps2",
    "ay_mps2",
    *(f"fz_{c}_n" for c in CORNERS),
    *(f"fx_{c}_n" for c in CORNERS),
    *(f"fy_{c}_n" for c in CORNERS),
    "yaw_moment_nm",
    *(f"ride_height_{c}_m" for c in CORNERS),
    *(f"slip_angle_{c}_rad" for c in CORNERS),
    *(f"slip_ratio_{c}" for c in CORNERS),
]
CONTRACT_OUTPUTS = {
    "/fusion/odometry": "nav_msgs/msg/Odometry",
    "/fusion/racing_line": "nav_msgs/msg/Path",
    "/chassis/corner_loads": "suspension_analysis_msgs/msg/CornerLoads",
    "/chassis/state": "suspension_analysis_msgs/msg/ChassisState",
    "/tyres/slip": "suspension_analysis_msgs/msg/TyreSlip",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}


def run_cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "suspension_analysis.report.cli", *map(str, args)],
        cwd=ROOT,
        env=node_env(),
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


SAMPLE = ROOT / "bags" / "sample_lmp1"


@pytest.fixture(scope="module")
def bag() -> Path:
    if not (SAMPLE / "bag" / "metadata.yaml").is_file():
        missing_data(f"sample bag not found at {SAMPLE}")
    return SAMPLE / "bag"


@pytest.fixture(scope="module")
def report(bag: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("report") / "out"
    proc = run_cli(bag, "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == ""  # no progress bar when stderr is not a terminal, no warnings
    (out / "stdout.txt").write_text(proc.stdout)
    return out


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="") as fh:
        header = next(csv.reader(fh))
    return header, np.loadtxt(path, delimiter=",", skiprows=1)


def test_all_four_outputs_with_every_contract_column(bag: Path, report: Path) -> None:
    for name in ("report.html", "results.csv", "summary.json"):
        assert (report / name).is_file() and (report / name).stat().st_size > 0
    assert (report / "results_bag" / "metadata.yaml").is_file()
    header, table = read_csv(report / "results.csv")
    assert header[: len(CONTRACT_COLUMNS)] == CONTRACT_COLUMNS
    n_imu = len(read_session(bag).imu)
    assert table.shape == (n_imu, len(header))  # one row per IMU sample
    contract = table[:, : len(CONTRACT_COLUMNS)]
    assert np.all(np.isfinite(contract[:, :13]))  # state columns always defined
    t = table[:, 0]
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)


def test_summary_duration_distance_and_laps_against_the_simulator_truth(bag: Path, report: Path) -> None:
    s = json.loads((report / "summary.json").read_text())
    truth = json.loads((SAMPLE / "truth_laps.json").read_text())
    imu = read_session(bag).imu
    assert s["duration_s"] == pytest.approx((imu.stamp_ns[-1] - imu.stamp_ns[0]) * 1e-9, abs=1e-6)
    assert s["duration_s"] == pytest.approx(truth["duration_s"], abs=0.03)
    assert s["distance_m"] == pytest.approx(truth["distance_m"], rel=1e-3)
    assert len(s["laps"]) == len(truth["laps"])
    for lap, ref in zip(s["laps"], truth["laps"], strict=True):
        assert set(lap) >= {"start_s", "end_s", "time_s"}
        assert lap["time_s"] == pytest.approx(lap["end_s"] - lap["start_s"])
        # 50 Hz IMU: the standing start is seen one or a few samples after the car moves (0.5 m/s).
        assert lap["start_s"] == pytest.approx(ref["start_s"], abs=0.1)
        assert lap["end_s"] == pytest.approx(ref["end_s"], abs=0.03)
    assert s["date_utc"].startswith("2026-05-28")


def test_results_bag_holds_every_output_topic_matching_the_csv(report: Path) -> None:
    b = read_bag(report / "results_bag")
    assert {k: v.msgtype for k, v in b.topics.items()} == CONTRACT_OUTPUTS
    header, table = read_csv(report / "results.csv")
    n = table.shape[0]
    for topic in ("/fusion/odometry", "/chassis/corner_loads", "/chassis/state", "/tyres/slip"):
        assert len(b.topics[topic]) == n
    fz = b.topics["/chassis/corner_loads"].columns["fz_n"]
    cols = [header.index(f"fz_{c}_n") for c in CORNERS]
    np.testing.assert_allclose(fz, table[:, cols], rtol=1e-8)
    odo = b.topics["/fusion/odometry"].columns
    np.testing.assert_allclose(
        odo["pose.pose.position.x"], table[:, header.index("x_m")], rtol=1e-8, atol=1e-6
    )
    assert str(odo["header.frame_id"][0]) == "map" and str(odo["child_frame_id"][0]) == "base_link"
    # Body-frame twist has the speed as its norm.
    v = np.stack([odo[f"twist.twist.linear.{a}"] for a in "xyz"], axis=1)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), table[:, header.index("speed_mps")], rtol=1e-6)
    # The corner loads carry the motion of their row (what slip_inversion reads): the odometry's twist
    # and the state's road-relative roll.
    loads = b.topics["/chassis/corner_loads"].columns
    np.testing.assert_array_equal(loads["velocity_mps"], v)
    w = np.stack([odo[f"twist.twist.angular.{a}"] for a in "xyz"], axis=1)
    np.testing.assert_array_equal(loads["angular_velocity_radps"], w)
    np.testing.assert_array_equal(loads["roll_road_rad"], b.topics["/chassis/state"].columns["roll_rad"])
    assert np.all(np.isfinite(loads["roll_road_rad"])) and np.all(np.isfinite(loads["velocity_mps"]))
    assert len(b.topics["/fusion/racing_line"]) == 2  # one per lap
    assert len(b.topics["/diagnostics"]) >= 180  # one a second


def test_report_is_self_contained_with_the_header(report: Path) -> None:
    page = (report / "report.html").read_text()
    for text in ("LMP1 prototype", "lmp1_tyre.tir", "2026-05-28", "Lap times", "Key numbers per lap"):
        assert text in page
    # Nothing is fetched at view time: no external script, style sheet, frame or image (plotly.js itself
    # is embedded; its text names web addresses it never loads here).
    assert not re.search(r'<(script|img|iframe)[^>]*\ssrc=|<link[^>]*\shref=', page)
    assert page.count('<div class="plot"') >= 10  # interactive figures (drawn: test_report_browser.py)
    assert "<img" not in page[page.index("</head>"):]


@pytest.fixture(scope="module")
def bad_bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("bad")
    s = demo_session(5.0, with_travel=False)
    (root / "no_metadata").mkdir()
    (root / "no_metadata" / "notes.txt").write_text("not a bag")
    (root / "random.mcap").write_bytes(np.random.default_rng(0).integers(0, 256, 4096, np.uint8).tobytes())
    return {
        "missing": root / "does_not_exist",
        "no_metadata": root / "no_metadata",
        "random": root / "random.mcap",
        "empty": write_bag(
            root / "empty",
            [TopicStream("/imu/data", "sensor_msgs/msg/Imu", np.zeros(0, np.int64), values={})],
        ),
        "wrong_type": write_bag(
            root / "wrong_type", [fix_stream(s.fix, topic="/imu/data"), fix_stream(s.fix)]
        ),
        "no_gps": write_bag(root / "no_gps", [imu_stream(s.imu)]),
        "good": write_input_bag(root / "good", s),
    }


@pytest.mark.parametrize(
    ("case", "needle"),
    [
        ("missing", "no such file"),
        ("no_metadata", "metadata.yaml"),
        ("random", "neither an MCAP"),
        ("empty", "no messages"),
        ("wrong_type", "/imu/data has type sensor_msgs/msg/NavSatFix"),
        ("no_gps", "/gps/fix"),
    ],
)
def test_each_bad_bag_gives_one_clear_line_and_nonzero_status(
    bad_bags: dict[str, Path], case: str, needle: str, tmp_path: Path
) -> None:
    proc = run_cli(bad_bags[case], "--out", tmp_path / "out")
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("bag_to_report: error:") and needle in lines[0]
    assert str(bad_bags[case].name) in lines[0]
    assert not (tmp_path / "out" / "report.html").exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--datum", "47.2,abc"], "--datum"),
        (["--vehicle", "/nonexistent/car.yaml"], "car.yaml"),
        (["--tyre", "/nonexistent/tyre.tir"], "tyre.tir"),
        (["--bogus"], "unrecognized arguments"),
        (["--sectors", "1200,abc"], "--sectors"),
        (["--sectors", "2400,1200"], "increasing"),
    ],
)
def test_bad_options_give_one_line(
    bad_bags: dict[str, Path], args: list[str], needle: str, tmp_path: Path
) -> None:
    proc = run_cli(bad_bags["good"], "--out", tmp_path, *args)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr


def test_success_prints_one_line_with_laps_best_lap_and_the_report(report: Path) -> None:
    lines = (report / "stdout.txt").read_text().strip().splitlines()
    s = json.loads((report / "summary.json").read_text())
    best = s["best_lap"]["time_s"]
    minutes, seconds = divmod(best, 60.0)
    assert len(lines) == 1, lines
    assert f"{len(s['laps'])} lap(s)" in lines[0]
    assert f"{int(minutes)}:{seconds:06.3f}" in lines[0]
    assert lines[0].endswith(str(report / "report.html"))


def test_a_non_empty_output_folder_is_refused_unless_forced(bad_bags: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("the engineer's notes")
    proc = run_cli(bad_bags["good"], "--out", out)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1 and len(lines) == 1 and "--force" in lines[0], proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]
    forced = run_cli(bad_bags["good"], "--out", out, "--force")
    assert forced.returncode == 0, forced.stderr
    assert (out / "report.html").is_file() and (out / "keep.txt").read_text() == "the engineer's notes"
    assert len(forced.stdout.strip().splitlines()) == 1


@pytest.mark.parametrize("inside", [False, True])
def test_out_naming_a_file_fails_at_once_with_one_line(
    bad_bags: dict[str, Path], tmp_path: Path, inside: bool
) -> None:
    target = tmp_path / "results.txt"
    target.write_text("x")
    out = target / "sub" if inside else target
    proc = run_cli(bad_bags["good"], "--out", out, "--force")
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1 and len(lines) == 1, proc.stderr
    assert "is a file" in lines[0] and "Errno" not in lines[0]
    assert target.read_text() == "x"


@pytest.mark.parametrize("text", ["hello\n", "rosbag2_bagfile_information: 3\n", "a: [1\n"])
def test_broken_metadata_gives_one_line_without_python_error_text(text: str, tmp_path: Path) -> None:
    bag = tmp_path / "broken"
    bag.mkdir()
    (bag / "metadata.yaml").write_text(text)
    proc = run_cli(bag, "--out", tmp_path / "out")
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1 and len(lines) == 1, proc.stderr
    assert "metadata.yaml" in lines[0]
    for python_text in ("TypeError", "KeyError", "subscriptable", "string indices", "Traceback"):
        assert python_text not in lines[0]


def test_understeer_column_is_the_signed_front_minus_rear_slip(report: Path) -> None:
    header, table = read_csv(report / "results.csv")
    col = {name: table[:, i] for i, name in enumerate(header)}
    u = col["understeer_rad"]
    diff = 0.5 * (col["slip_angle_fl_rad"] + col["slip_angle_fr_rad"]) - 0.5 * (
        col["slip_angle_rl_rad"] + col["slip_angle_rr_rad"]
    )
    turning = np.isfinite(u) & (u != 0.0)
    assert turning.mean() > 0.3  # the sample bag is mostly corners
    np.testing.assert_allclose(np.abs(u[turning]), np.abs(diff[turning]), rtol=1e-6, atol=1e-8)  # CSV digits
    # left turns (a_y > 0) keep the sign of the difference, right turns flip it
    left, right = turning & (col["ay_mps2"] > 3.0), turning & (col["ay_mps2"] < -3.0)
    assert np.all(np.sign(u[left]) == np.sign(diff[left])) and np.all(np.sign(u[right]) == -np.sign(diff[right]))
    s = json.loads((report / "summary.json").read_text())
    assert set(s["session"]["understeer_by_phase_rad"]) == {"entry", "apex", "exit"}
    page = (report / "report.html").read_text()
    assert "understeer angle" in page and "Transient yaw moment by corner phase" in page


def test_absolute_ride_heights_bottoming_warning_and_gradients(report: Path) -> None:
    from suspension_analysis.chassis.vehicle import load_vehicle

    header, table = read_csv(report / "results.csv")
    col = {name: table[:, i] for i, name in enumerate(header)}
    g = load_vehicle(None).geometry
    s = json.loads((report / "summary.json").read_text())
    lowest = []
    for i, c in enumerate(CORNERS):
        np.testing.assert_allclose(
            col[f"ride_height_abs_{c}_m"], g.static_ride_height_m[i] + col[f"ride_height_{c}_m"], atol=2e-9
        )
        lowest.append(float(np.nanmin(col[f"ride_height_abs_{c}_m"])))
    np.testing.assert_allclose(s["ride_height_abs_min_m"], lowest, atol=1e-8)
    # The sample car's floor goes under the road at the front: one warning per bottoming corner, placed.
    bottoming = [w for w in s["warnings"] if w.startswith("bottoming at ")]
    assert s["read_warnings"] == [] and len(bottoming) == sum(x <= g.bottoming_ride_height_m for x in lowest) >= 2
    fl = next(w for w in bottoming if w.startswith("bottoming at fl:"))
    assert f"lowest {1000 * lowest[0]:.1f} mm" in fl and "lap " in fl and " m, x " in fl
    page = (report / "report.html").read_text()
    assert page.count('class="banner warning bottoming"') == len(bottoming)
    # Gradients against a fit of the CSV's own columns (road-relative roll / pitch).
    for key, acc, ang in (("roll_gradient_deg_per_g", col["ay_mps2"], col["chassis_roll_road_rad"]),
                          ("pitch_gradient_deg_per_g", -col["ax_mps2"], col["chassis_pitch_road_rad"])):
        m = np.isfinite(ang) & (np.abs(acc) >= 2.0)
        slope = np.degrees(np.polyfit(acc[m] / 9.80665, ang[m], 1)[0])
        assert s[key] == pytest.approx(slope, rel=1e-4) and s[key] > 0


def test_lap_and_lap_distance_columns_follow_the_laps(report: Path) -> None:
    header, table = read_csv(report / "results.csv")
    col = {name: table[:, i] for i, name in enumerate(header)}
    s = json.loads((report / "summary.json").read_text())
    t, lap, dist = col["t_s"], col["lap"], col["lap_distance_m"]
    for k, entry in enumerate(s["laps"], start=1):
        inside = (t >= entry["start_s"] + 0.05) & (t < entry["end_s"] - 0.05)
        assert np.all(lap[inside] == k)
        d = dist[lap == k]
        assert d[0] < 5.0 and np.all(np.diff(d) >= 0)
        # the lap's distance is its path length: the speed integrated over the lap
        sel = lap == k
        assert d[-1] == pytest.approx(np.trapezoid(col["speed_mps"][sel], t[sel]), rel=5e-3)
    assert np.all(np.isnan(lap[t < s["laps"][0]["start_s"] - 0.05]))


def test_sector_splits_from_the_command_line(bag: Path, report: Path, tmp_path: Path) -> None:
    default = json.loads((report / "summary.json").read_text())["sectors"]
    length = default["boundaries_m"][-1]
    splits = [round(length * f) for f in (0.2, 0.45, 0.8)]
    proc = run_cli(bag, "--out", tmp_path / "out", "--sectors", ",".join(map(str, splits)))
    assert proc.returncode == 0, proc.stderr
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    sec = s["sectors"]
    assert sec["boundaries_m"] == pytest.approx([0.0, *splits, length])
    assert [row["lap"] for row in sec["laps"]] == [row["lap"] for row in default["laps"]]
    for row, before in zip(sec["laps"], default["laps"], strict=True):
        # the same laps cut at other points: four sectors adding up to the same lap time
        assert len(row["times_s"]) == 4 and sum(row["times_s"]) == pytest.approx(sum(before["times_s"]), abs=1e-6)
    best = next(row for row in sec["laps"] if row["lap"] == s["best_lap"]["lap"])
    assert sum(best["times_s"]) == pytest.approx(s["best_lap"]["time_s"], abs=1e-6)
    assert sec["theoretical_best_s"] <= s["best_lap"]["time_s"] + 1e-9
    beyond = run_cli(bag, "--out", tmp_path / "beyond", "--sectors", f"{length / 2:.0f},{length + 100:.0f}")
    lines = beyond.stderr.strip().splitlines()
    assert beyond.returncode == 1 and len(lines) == 1 and "sector splits must increase strictly inside" in lines[0]
