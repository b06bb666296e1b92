# One instant of the flat output of the trajectory: all a differential-flatness controller needs (ENU, SI).
std_msgs/Header header             # stamp = (sim) time, frame_id = "map"
string plan_id
float64 trajectory_time            # s since the start of the trajectory
geometry_msgs/Point position       # m
geometry_msgs/Vector3 velocity     # m/s
geometry_msgs/Vector3 acceleration # m/s^2
geometry_msgs/Vector3 jerk         # m/s^3
geometry_msgs/Vector3 snap         # m/s^4
float64 heading                    # rad, ENU yaw of the plan's camera yaw reference (before smoothing)
float64 heading_rate               # rad/s
