# Vehicle file: LMP1 prototype (the study's car). Read by suspension_analysis.chassis.vehicle.load_vehicle.
#
# Conventions: SI units; body frame ISO 8855 / REP-103 (x forward, y left, z up, origin at the
# whole-car CoG); corner order front_left, front_right, rear_left, rear_right. A "per corner" value
# is a mapping of the four corner names or {front: v, rear: v} (same on both sides of the axle).
#
# Provenance: "study" = the study's tables (masses, inertia, corner and ride-height-point vectors,
# tyre pressure). Every other figure is chosen for a high-downforce prototype (the study gives none);
# the reasoning is next to each one.

schema_version: 1                      # format version of this file (integer)
name: LMP1 prototype (study defaults)  # free text, shown in the report

mass:
  total_kg: 955.5            # kg, whole car as run (study)
  front_axle_kg: 506.41      # kg, front axle, sprung + unsprung (study)
  rear_axle_kg: 449.08       # kg, rear axle (study); 506.41 / 955.5 = 53.0 % front (study)
  sprung_front_kg: 434.41    # kg, front sprung mass (study)
  sprung_rear_kg: 373.08     # kg, rear sprung mass (study)
  unsprung_front_kg: 72.0    # kg, both front corners together: 36 kg each (study)
  unsprung_rear_kg: 76.0     # kg, both rear corners together: 38 kg each (study)
  inertia_kgm2:              # kg*m^2, whole-car inertia tensor at the CoG, body axes (study: diagonal)
    - [168.0, 0.0, 0.0]      #   Ixx roll
    - [0.0, 990.0, 0.0]      #   Iyy pitch
    - [0.0, 0.0, 1140.0]     #   Izz yaw

geometry:
  corners_m:                 # m, CoG to tyre contact-patch centre at static ride height (study)
    front_left: [1.4110, 0.5172, -0.3249]
    front_right: [1.4110, -0.5172, -0.3249]
    rear_left: [-1.6140, 0.4940, -0.3449]
    rear_right: [-1.6140, -0.4940, -0.3449]
    # derived: wheelbase 3.025 m, tracks 1.0344 / 0.9880 m, CoG height 0.335 m, rake 0.38 deg nose down.
    # Note: the moment balance of these x positions puts 53.36 % of the weight on the front axle,
    # the table's axle masses 53.00 %; static loads are computed from the geometry (see Vehicle).
  ride_height_points_m:      # m, CoG to the four floor ride-height measuring points (study)
    front_left: [1.211, 0.150, -0.3145]
    front_right: [1.211, -0.150, -0.3145]
    rear_left: [-1.314, 0.070, -0.2895]
    rear_right: [-1.314, -0.070, -0.2895]
    # derived static ride heights above the contact-patch plane: about 12 mm front, 53 mm rear.
  bottoming_ride_height_m: 0.002  # m, absolute ride height (floor above the road) at or below which a
                                  # ride-height point bottoms: the skid block's wear margin (default 0)
  imu_lever_arm_m: [0.0, 0.0, 0.0]      # m, CoG to IMU: the study mounts the IMU at the CoG
  gps_lever_arm_m: [-0.25, 0.0, 0.68]   # m, CoG to GPS antenna: roof centre just behind the CoG,
                                        # about 1.0 m above the ground (closed-cockpit roof height)
  # IMU mounting (optional; default: the IMU axes are the body axes, x forward, y left, z up). The
  # rotation of the IMU's axes in base_link, applied to both the gyro and the accelerometer, offline and
  # live: a vector measured in IMU axes is R v in body axes, R = Rz(yaw) Ry(pitch) Rx(roll) (the ROS/tf2
  # roll-pitch-yaw convention, rad). Give the three angles or a unit quaternion [x, y, z, w], not both.
  # Examples: an IMU mounted upside down with x forward is roll pi; a forward-right-down IMU
  # (NED-style axes) is also roll pi; one with x to the left is yaw pi/2.
  imu_mounting_rpy_rad: [0.0, 0.0, 0.0]  # rad, roll, pitch, yaw of the IMU axes in base_link
  # imu_mounting_quaternion_xyzw: [0.0, 0.0, 0.0, 1.0]   # the same as a quaternion (instead)

suspension:
  # Ride rates are chosen for ride frequencies of 4.5 Hz front / 4.2 Hz rear (issue: 3-5 Hz; stiff
  # aero platform, front stiffer to hold the splitter height). Ride rate k_r = (2 pi f)^2 m_s,corner
  # with m_s,corner = 217.2 / 186.5 kg gives 173.6 / 129.9 kN/m; with the tyre in series
  # (1/k_r = 1/k_w + 1/k_t, k_t = 340 kN/m) the wheel rates are:
  wheel_rate_n_per_m: {front: 350000.0, rear: 210000.0}   # N/m at the wheel (springs only)
  motion_ratio: {front: 1.40, rear: 1.30}   # wheel travel / damper travel: pushrod-rocker layouts
                                            # move the damper less than the wheel (typical 1.2-1.5)
  damping_n_s_per_m: {front: 4300.0, rear: 3450.0}  # N*s/m at the wheel: 0.35 of critical for the
                                            # sprung mode (c = 2 zeta sqrt(k_r m_s)); gives about 0.4
                                            # for the unsprung (wheel-hop, ~20 Hz) mode
  roll_stiffness_n_m_per_rad: {front: 380000.0, rear: 230000.0}
    # N*m/rad per axle, springs + anti-roll bar, tyres excluded. Springs alone give k_w t^2 / 2 =
    # 187 / 102.5 kN*m/rad; the bars add the rest. Total 610 kN*m/rad gives a roll gradient of about
    # 0.25 deg/g (m_s g h_s / K), stiff as prototypes are, with 62 % of the roll stiffness at the
    # front (a few points above the 53 % weight distribution for a stable, mildly understeering car).
  static_camber_rad: {front: -0.05236, rear: -0.03491}  # rad: -3.0 deg front, -2.0 deg rear
                                            # (negative = top leaning inboard; usual prototype values)
  static_toe_rad: {front: -0.00175, rear: 0.00349}      # rad: 0.1 deg toe-out front for turn-in,
                                            # 0.2 deg toe-in rear for stability (positive = toe-in)

dampers:
  # Low/high-speed knee of the damper curves, m/s of damper (potentiometer) velocity: the damper
  # histograms split their bump/rebound quadrants here and mark it. One number (every corner), or
  # {front: v, rear: v}, or the four corners. Optional: a missing key or section is 0.025 m/s, where a
  # race damper typically changes from its bleed (low speed: body motion) to its shim stack (high
  # speed: kerbs, bumps).
  knee_bump_mps: 0.025       # m/s in bump
  knee_rebound_mps: 0.025    # m/s in rebound (a speed: positive)

tyres:
  vertical_stiffness_n_per_m: {front: 340000.0, rear: 340000.0}
    # N/m radial stiffness: the shared MF 6.1 reference tyre has 315 kN/m at 260 kPa; an 18-inch
    # prototype slick (about 710 mm diameter, low profile) at 185 kPa is of the same order. 340 kN/m.
  pressure_pa: {front: 185000.0, rear: 185000.0}   # Pa gauge, running pressure (study: 185 kPa)
  loaded_radius_m: {front: 0.340, rear: 0.345}     # m, wheel-centre height when loaded: 710-720 mm
                                                   # slicks, a few mm of tyre deflection
  tir_file:                  # MF 6.1 tyre property files per axle, relative to this file's folder
    front: lmp1_tyre.tir
    rear: lmp1_tyre.tir

aero:
  # Downforce: 0.5 rho CzA v^2. CzA 5.8 m^2 gives 29.2 kN = 3.1 x weight at the 91.6 m/s
  # (330 km/h) top speed that 600 kW and CdA 1.30 m^2 reach (v = (2 P / (rho CdA))^(1/3)); the issue
  # asks for about 3 x weight at top speed. Lift-to-drag 4.5, usual for a high-downforce prototype.
  cza_m2: 5.8                # m^2, downforce coefficient x frontal area, whole car
  balance_front: 0.47        # front share of downforce: a little behind the 53 % weight
                             # distribution, for high-speed stability (typical 45-48 %)
  cda_m2: 1.30               # m^2, drag coefficient x frontal area
  air_density_kg_per_m3: 1.20   # kg/m^3, dry air at about 20 degC and 1013 hPa
  # drag_height_m: 0.335     # m above the ground, height of the drag's line of action (its pitch
                             # moment D h_d moves load to the rear); unset = the CoG height (0.335 m here)
  # ride_height_map:         # optional: CzA per axle over ride-height changes from static (m)
  #   front_ride_height_m: [-0.02, 0.0, 0.02]
  #   rear_ride_height_m: [-0.02, 0.0, 0.02]
  #   cza_front_m2: [[..3..], [..3..], [..3..]]   # rows: front ride height, columns: rear
  #   cza_rear_m2: [[..3..], [..3..], [..3..]]

drivetrain:
  driven_axle: rear          # front | rear | all (with drive_front_fraction, 0..1)
  brake_balance_front: 0.56  # front share of brake force: slightly above the static 53 % front
                             # weight because braking transfers load forward
  max_power_w: 600000.0      # W at the wheels: engine plus hybrid deployment of an LMP1 (about
                             # 735 kW combined) less driveline losses

sensors:
  gps_latency_s: 0.0         # s, fix stamp minus true measurement time; 0 when the logger stamps
                             # with the receiver's epoch (PPS) time, set it if the logger stamps on arrival
  # Damper potentiometers on /suspension/travel (sensor_msgs/JointState), optional; defaults: the
  # corner names below, metres, positive in compression. Offline (bag_to_report) and live
  # (load_estimator) read them the same way: travel_m = sign * scale_m_per_unit * logged value.
  potentiometers:
    joint_names:             # the JointState name the logger gives each corner
      front_left: front_left
      front_right: front_right
      rear_left: rear_left
      rear_right: rear_right
    scale_m_per_unit:        # m per logged unit, per corner or {front, rear}: 1 for m, 0.001 for mm
      front: 1.0
      rear: 1.0
    sign:                    # +1, or -1 where the logged value grows in rebound; per corner or {front, rear}
      front: 1
      rear: 1
  # potentiometer_static_m: {front_left: 0.021, front_right: 0.0235, rear_left: 0.028, rear_right: 0.0265}
    # m, optional: the four damper potentiometer readings at static ride height (driver in, on the
    # set-up pad), as damper travel (after sign and scale above), per corner or {front, rear}.
    # Used as the offsets when given; unset: the median
    # reading at a standstill in the log, else a joint fit of the offsets with the aero coefficients.

# Steering angle on the optional steer input (default topic /vehicle/steering_angle, std_msgs/Float64,
# or sensor_msgs/JointState: the joint named joint_name, else position[0]), rad, positive steering left.
# Used for the understeer angle delta - L * r / V (results.csv understeer_angle_rad); without the topic
# that column is NaN. Offline (bag_to_report) and live (slip_inversion) convert it the same way:
# road-wheel angle = logged angle / ratio.
steering:
  signal: wheel              # wheel: the front road-wheel angle; handwheel: the steering-wheel angle
  ratio: 1.0                 # steering-wheel angle / road-wheel angle (1.0 with signal: wheel; ~8-15 racing)
  # joint_name: steering     # JointState joint holding the angle (unset: position[0])
