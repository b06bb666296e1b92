# Waypoint w_i of a flight plan (thesis (1.1)), map frame (ENU, metres).
string TYPE_STOP="stop"
string TYPE_LOCK="lock"
string TYPE_SPHERE="sphere"
geometry_msgs/Point position
string type              # as submitted
string prepared_type     # after preprocessing (thesis §3.2): "stop" where the plan is split
float64 radius           # validation radius r_wi as submitted (m, sphere only, else 0)
float64 prepared_radius  # after the 1/3-of-neighbour-distance reduction (m)
