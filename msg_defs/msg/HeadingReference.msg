# Heading reference from the camera controller (NMFC virtual model output, thesis §5.3), ENU.
std_msgs/Header header
float64 heading          # rad, ENU yaw (CCW from East)
float64 yaw_rate         # rad/s
float64 yaw_acceleration # rad/s^2
float64 feedforward      # the virtual model's input u (thesis (5.13))
