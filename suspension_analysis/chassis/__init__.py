"""Six-DOF chassis model: pure numpy/scipy, never rclpy, io, report or nodes.

Modules (corner order front_left, front_right, rear_left, rear_right; body frame ISO 8855):

- :mod:`vehicle` - the vehicle file (schema, validation, loader) and :mod:`errors` (``VehicleFileError``).
- :mod:`rigid_body` - R I R^T, filtered angular acceleration, Newton-Euler, parallel axis, point kinematics.
- :mod:`loads` - corner loads: load-transfer model, potentiometer model, uncertainty-weighted fusion.
- :mod:`forces` - per-wheel Fx, Fy by axle balance and load share; yaw moment.
- :mod:`balance` - understeer/oversteer flag, corner phases, balance share per phase.
- :mod:`ride_height` - ride heights from potentiometers and tyre deflection, kinematic cross-check.
- :mod:`slip` - slip per corner from the inverse MF 6.1, kinematic rear slip check.
- :mod:`transmissibility` - H1 transmissibility, natural frequency and damping, damper histograms.
- :mod:`model` - :func:`model.analyse_chassis`, the whole chain over a session (offline door).
- :mod:`live` - :class:`live.LiveChassisEstimator`, the causal chunked chain (live door).
- :mod:`model_errors` - ``ChassisModelError`` for bad input to the model functions.
"""
