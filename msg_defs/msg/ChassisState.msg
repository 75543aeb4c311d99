# Chassis balance and attitude, estimated by the load_estimator node.
#
# Arrays of four hold values in the fixed corner order:
#   [0] front_left, [1] front_right, [2] rear_left, [3] rear_right.

# Balance flag values (field `balance`).
uint8 BALANCE_NEUTRAL=0
# Yaw moment about the CoG below -threshold: the car resists turning (understeer).
uint8 BALANCE_UNDERSTEER=1
# Yaw moment about the CoG above +threshold: the car turns more than the path asks (oversteer).
uint8 BALANCE_OVERSTEER=2

# stamp: IMU measurement time; frame_id: base_link.
std_msgs/Header header

# Yaw moment about the CoG from the tyre forces, N*m, positive counter-clockwise seen from above
# (turning the nose left). Its sign relative to the turn direction gives the balance.
float64 yaw_moment_nm
# One of the BALANCE_* constants; threshold is a load_estimator parameter (default 250 N*m).
uint8 balance

# Ride height change from static at the four ride-height points (vehicle file), m.
# Positive means the chassis is higher than at rest at that point.
float64[4] ride_height_m
# Heave: mean of the four ride-height changes, m (positive up).
float64 heave_m
# Rake: rear mean minus front mean ride-height change, m (positive = rear higher, nose down).
float64 rake_m

# Chassis attitude relative to the road plane (ENU), rad: roll positive right side down
# (rotation about +x), pitch positive nose down (rotation about +y), REP-103.
float64 roll_rad
float64 pitch_rad

# Body-frame acceleration with gravity removed, m/s^2 (x forward, y left).
float64 ax_mps2
float64 ay_mps2
# Speed over ground, m/s.
float64 speed_mps
