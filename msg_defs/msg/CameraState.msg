# Camera yaw-pitch-roll (intrinsic Z-Y'-X'', radians; yaw CCW from East, pitch positive looks down, FLU) and zoom.
float64 yaw
float64 pitch
float64 roll
float64 zoom 1.0
