# One piece of an exact trajectory (one leg, or one stationary hold piece). ENU, metres, seconds.
# Time convention: the piece covers trajectory time [t_start, t_start + duration].
#
# "bspline": clamped B-spline; knots are absolute trajectory times (s), degree k,
#   control points (n x 3) flattened row-major (x0, y0, z0, x1, ...).
# "polynomial": coefficients ((degree+1) x 3) flattened row-major (c0x, c0y, c0z, c1x, ...), ascending powers of
#   the normalised time tau = (t - t_start) / duration in [0, 1].
string REPR_BSPLINE="bspline"
string REPR_POLYNOMIAL="polynomial"
string representation
uint32 segment           # 1-based index of the plan leg this piece flies
float64 t_start
float64 duration
uint32 degree
float64[] knots
float64[] control_points
float64[] coefficients
