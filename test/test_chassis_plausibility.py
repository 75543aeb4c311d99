"""Lifted wheels and the vehicle-file fit warnings against constructed loads."""

from __future__ import annotations

import numpy as np

from suspension_analysis.chassis.plausibility import lifted_loads, vehicle_fit_warnings


def test_negative_loads_are_lifted_wheels_and_a_wrong_sign_is_named() -> None:
    rng = np.random.default_rng(2)
    n = 2000
    static = np.array([2600.0, 2600.0, 2300.0, 2300.0])
    dyn = rng.normal(0.0, 800.0, (n, 4))
    model = static + dyn
    pot = model.copy()
    pot[:, 1] = static[1] - dyn[:, 1] * 3.5  # front right: potentiometer sign (and scale) wrong
    std = np.full((n, 4), 200.0)
    fused = 0.5 * (model + pot)
    fz, lifted = lifted_loads(fused)
    assert (fz >= 0).all() and (lifted == (fused < 0)).all() and (fz[~lifted] == fused[~lifted]).all()
    warn = vehicle_fit_warnings(fused, model, std, pot, std, static)
    assert warn and all(w.startswith("front_right") for w in warn)
    assert any("potentiometer sign" in w for w in warn)
    # a 30 % too-light car file: every corner's model below the potentiometers by a constant (> 2 sigma)
    pot2 = model + 0.3 * static
    warn2 = vehicle_fit_warnings(0.5 * (model + pot2), model, std, pot2, std, static)
    assert len(warn2) == 4 and all("mass or CoG" in w for w in warn2)
    assert vehicle_fit_warnings(model, model, std, model + rng.normal(0, 100.0, (n, 4)), std, static) == []
