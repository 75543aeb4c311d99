"""``simulate_lap``: write a simulated session as a contract bag plus its truth.

    simulate_lap --out DIR [--laps N] [--duration-s S] [--imu-rate HZ] [--gps-rate HZ] [--pot-rate HZ]
                 [--seed N] [--outage START,DURATION]... [--vehicle FILE] [--gzip-truth] [--overwrite]

Writes DIR/bag/ (rosbag2, mcap), DIR/truth.csv (or .csv.gz), DIR/truth_laps.json and DIR/truth_meta.json.
Bad arguments or input end with one line on stderr and a non-zero status.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from suspension_analysis.errors import SuspensionAnalysisError

EXIT_USAGE = 2
EXIT_ERROR = 1


class _Parser(argparse.ArgumentParser):
    """argparse that reports errors as one line (no usage dump) and exits with status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"simulate_lap: error: {message}\n")
        raise SystemExit(EXIT_USAGE)


def _outage(text: str) -> tuple[float, float]:
    try:
        start, dur = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START,DURATION in seconds, got {text!r}") from None
    if start < 0 or dur <= 0:
        raise argparse.ArgumentTypeError(f"START must be >= 0 and DURATION > 0, got {text!r}")
    return start, dur


def _positive(kind: type) -> argparse._ActionType:  # type: ignore[name-defined]
    def parse(text: str) -> float | int:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a {kind.__name__}, got {text!r}") from None
        if not value > 0:
            raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
        return value  # type: ignore[no-any-return]
    return parse


def build_parser() -> argparse.ArgumentParser:
    """The command's argument parser."""
    p = _Parser(prog="simulate_lap", description="Simulate laps of the project's circuit and write a "
                "contract bag (mcap) with ground truth.")
    p.add_argument("--out", required=True, type=Path, help="output folder (bag/ and truth files go in it)")
    p.add_argument("--laps", type=_positive(int), default=2, help="timed laps, first from a standing start")
    p.add_argument("--duration-s", type=_positive(float), default=None,
                   help="session length in seconds (laps are added as needed)")
    p.add_argument("--imu-rate", type=_positive(float), default=200.0, help="IMU rate, Hz")
    p.add_argument("--gps-rate", type=_positive(float), default=10.0, help="GPS fix and velocity rate, Hz")
    p.add_argument("--pot-rate", type=_positive(float), default=200.0, help="potentiometer rate, Hz")
    p.add_argument("--seed", type=int, default=0, help="random seed (road and sensors)")
    p.add_argument("--outage", type=_outage, action="append", default=[], metavar="START,DURATION",
                   help="GPS outage window in seconds since the session start (repeatable)")
    p.add_argument("--vehicle", type=Path, default=None, help="vehicle file (default: bundled LMP1)")
    p.add_argument("--gzip-truth", action="store_true", help="write truth.csv.gz instead of truth.csv")
    p.add_argument("--overwrite", action="store_true", help="replace an existing bag in --out")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``simulate_lap``; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        # imported here so that --help and argument errors stay fast
        from suspension_analysis.chassis.vehicle import load_vehicle
        from suspension_analysis.io import write_input_bag
        from suspension_analysis.sim.sensors import GpsParams, ImuParams, PotParams
        from suspension_analysis.sim.session import SessionConfig, simulate_session, write_truth

        vehicle = load_vehicle(args.vehicle)
        cfg = SessionConfig(laps=args.laps, duration_s=args.duration_s, seed=args.seed)
        cfg = replace(cfg, imu=ImuParams(rate_hz=args.imu_rate), pot=PotParams(rate_hz=args.pot_rate),
                      gps=GpsParams(rate_hz=args.gps_rate, outages=tuple(args.outage)))
        out: Path = args.out
        bag = out / "bag"
        if bag.exists() and not args.overwrite:
            raise SuspensionAnalysisError(f"{bag} exists (use --overwrite to replace it)")
        result = simulate_session(vehicle, cfg)
        out.mkdir(parents=True, exist_ok=True)
        write_input_bag(bag, result.session, overwrite=args.overwrite)
        write_truth(result, out, compress=args.gzip_truth)
    except SuspensionAnalysisError as exc:
        sys.stderr.write(f"simulate_lap: error: {exc}\n")
        return EXIT_ERROR
    except OSError as exc:
        sys.stderr.write(f"simulate_lap: error: {exc.filename or ''}: {exc.strerror or exc}\n")
        return EXIT_ERROR
    laps = ", ".join(f"{lap['time_s']:.2f}" for lap in result.laps)
    sys.stdout.write(f"wrote {bag} and truth ({result.table['t_s'][-1]:.1f} s, laps: {laps} s)\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
