"""The vehicle and tyre models a report uses (light imports: read before the heavy report modules)."""

from __future__ import annotations

from pathlib import Path

from suspension_analysis.chassis.vehicle import Vehicle, load_vehicle
from suspension_analysis.tyre.model import TyreModel, load_tir


def load_models(
    vehicle_path: str | Path | None, tyre_path: str | Path | None
) -> tuple[Vehicle, TyreModel, TyreModel, tuple[Path, Path]]:
    """The vehicle file (bundled LMP1 by default) and its tyres (or ``tyre_path`` on both axles)."""
    vehicle = load_vehicle(vehicle_path)
    if tyre_path is not None:
        p = Path(tyre_path).expanduser()
        model = load_tir(p)
        return vehicle, model, model, (p, p)
    front, rear = vehicle.tyres.tir_files
    tf = load_tir(front)
    tr = tf if rear == front else load_tir(rear)
    return vehicle, tf, tr, (front, rear)
