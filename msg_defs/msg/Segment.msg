# Leg i, from waypoint i-1 to waypoint i (the `segment` of waypoint i in the plan file).
float64 speed            # reference speed v_i as submitted (m/s; 0 on a hold leg)
float64 prepared_speed   # clamped reference nu_i (thesis (3.5), (5.11)): envelope, v_min, camera cap (m/s)
float64 corridor_radius  # r_corr,i (m; 0 on a hold leg)
bool is_hold             # stationary piece (a panorama)
float64 hold             # hold duration as submitted (s)
float64 prepared_hold    # hold duration after camera ramps are accounted for (s)
CameraBehaviour yaw
CameraBehaviour pitch
CameraBehaviour roll
CameraBehaviour zoom
