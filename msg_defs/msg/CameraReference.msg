# Camera attitude reference (thesis §5.3-5.4), map frame.
std_msgs/Header header
geometry_msgs/Quaternion orientation    # camera body frame (x = optical axis, FLU) in map
geometry_msgs/Vector3 angular_velocity  # rad/s, in map
float64 zoom                            # magnification
float64 zoom_rate                       # 1/s
