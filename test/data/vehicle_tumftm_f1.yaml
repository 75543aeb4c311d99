# Vehicle file: the F1 car of TUMFTM laptime-simulation (github:TUMFTM/laptime-simulation, commit
# afa0aa710adb9fdd23fa3d6fbdd6a13664253616, laptimesim/input/vehicles/F1_Shanghai.ini, LGPL-3.0), written in
# this project's schema for the independent load check (bench/bench_independent_loads.py). Read by
# suspension_analysis.chassis.vehicle.load_vehicle; conventions as config/vehicle_lmp1.yaml.
#
# Provenance: "tumftm" = a value of F1_Shanghai.ini (lf 1.968 m, lr 1.632 m, h_cog 0.335 m, sf = sr 1.6 m,
# m 733 kg, c_w_a 1.56 m^2, c_z_a_f 2.20 m^2, c_z_a_r 2.68 m^2, rho_air 1.18 kg/m^3, RWD, 575 kW + 120 kW).
# Everything else (inertia, unsprung masses, springs, dampers, tyres) is not in that file (its load
# formula is a rigid car) and is chosen so that this project's model has the formula's assumptions:
# - lateral transfer split between the axles as the static weight (lr / l front): roll stiffness split
#   181.3 / 218.7 kN m/rad = 45.33 % front, unsprung masses in the same ratio, equal loaded radii;
# - drag does not pitch the car: drag_height_m 0 (the formula's longitudinal transfer is m a_x h / l only);
# - no aero ride-height map (constant CzA per axle).

schema_version: 1
name: TUMFTM F1 (F1_Shanghai.ini)

mass:
  total_kg: 733.0            # kg (tumftm)
  front_axle_kg: 332.2867    # kg, m lr / l = 733 x 1.632 / 3.6 (tumftm geometry)
  rear_axle_kg: 400.7133     # kg, m lf / l
  sprung_front_kg: 305.0867  # kg, axle less unsprung
  sprung_rear_kg: 367.9133   # kg
  unsprung_front_kg: 27.2    # kg, both front corners: 60 kg unsprung in all, split as the weight
  unsprung_rear_kg: 32.8     # kg, (45.33 / 54.67 %) so the unsprung lateral transfer splits as the formula's
  inertia_kgm2:              # kg m^2, chosen for an F1 car (diagonal)
    - [120.0, 0.0, 0.0]
    - [0.0, 850.0, 0.0]
    - [0.0, 0.0, 950.0]

geometry:
  corners_m:                 # m, CoG to contact patch: lf, lr, half tracks, -h_cog (tumftm)
    front_left: [1.968, 0.8, -0.335]
    front_right: [1.968, -0.8, -0.335]
    rear_left: [-1.632, 0.8, -0.335]
    rear_right: [-1.632, -0.8, -0.335]
  ride_height_points_m:      # m, floor measuring points (chosen): about 35 mm front, 55 mm rear static
    front_left: [1.60, 0.15, -0.300]
    front_right: [1.60, -0.15, -0.300]
    rear_left: [-1.20, 0.10, -0.280]
    rear_right: [-1.20, -0.10, -0.280]
  imu_lever_arm_m: [0.0, 0.0, 0.0]
  gps_lever_arm_m: [0.3, 0.0, 0.55]     # m, antenna on the airbox, ahead of and above the CoG (chosen)
  imu_mounting_rpy_rad: [0.0, 0.0, 0.0]

suspension:
  wheel_rate_n_per_m: {front: 120000.0, rear: 140000.0}   # N/m (chosen: ride 3.8 / 3.6 Hz with the tyre)
  motion_ratio: {front: 1.0, rear: 1.0}
  damping_n_s_per_m: {front: 2530.0, rear: 2930.0}        # N s/m at the wheel, 0.35 of critical (chosen)
  roll_stiffness_n_m_per_rad: {front: 181333.0, rear: 218667.0}
    # N m/rad: 400 kN m/rad in all, split 45.33 % front = lr / l, the formula's lateral split (springs
    # k t^2 / 2 = 153.6 / 179.2 kN m/rad, the bars the rest)
  static_camber_rad: {front: -0.05236, rear: -0.02618}    # rad, -3.0 / -1.5 deg (chosen)
  static_toe_rad: {front: 0.0, rear: 0.0}

tyres:
  vertical_stiffness_n_per_m: {front: 300000.0, rear: 300000.0}   # N/m (chosen)
  pressure_pa: {front: 185000.0, rear: 185000.0}
  loaded_radius_m: {front: 0.330, rear: 0.330}   # m, equal front and rear (13-inch wheels, 660 mm tyres; the
                                                 # unsprung lateral transfer then splits as the formula's)
  tir_file:                  # the project's MF 6.1 file (the formula has no tyre model for loads)
    front: ../../config/lmp1_tyre.tir
    rear: ../../config/lmp1_tyre.tir

aero:
  cza_m2: 4.88               # m^2, c_z_a_f + c_z_a_r = 2.20 + 2.68 (tumftm)
  balance_front: 0.450820    # 2.20 / 4.88 (tumftm): the formula puts each axle's CzA on its own axle
  cda_m2: 1.56               # m^2 (tumftm, DRS closed)
  air_density_kg_per_m3: 1.18   # (tumftm)
  drag_height_m: 0.0         # m: the formula has no drag pitch moment (drag at ground level)

drivetrain:
  driven_axle: rear          # (tumftm: RWD)
  brake_balance_front: 0.56  # chosen
  max_power_w: 683000.0      # W, 575 kW engine + 120 kW electric x 0.9 (tumftm)

sensors:
  gps_latency_s: 0.0
