"""The vehicle and tyre models a report uses (light imports: read before the heavy report modules)."""

from __future__ import annotations

from pathlib import Path

from suspension_analysis.chassis.vehicle import Vehicle, resolve_vehicle
from suspension_analysis.tyre.model import TyreModel, load_tir


def load_models(
    vehicle_path: str | Path | None, tyre_path: str | Path | None
) -> tuple[Vehicle, TyreModel, TyreModel, tuple[Path, Path]]:
    """The vehicle file (unset: the bundled LMP1) and its tyres (or ``tyre_path`` on both axles), resolved
    as every node resolves them (:func:`~suspension_analysis.chassis.vehicle.resolve_vehicle`)."""
    setup = resolve_vehicle(vehicle_path, tir_front=tyre_path, tir_rear=tyre_path)
    front, rear = setup.tir_front, setup.tir_rear
    tf = load_tir(front)
    tr = tf if rear == front else load_tir(rear)
    return setup.vehicle, tf, tr, (front, rear)
