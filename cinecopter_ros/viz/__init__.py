"""Looking at recorded flights: a rerun recording (`rerun_view.write_rrd`) and a flight report (`report.write_report`).

Modules: `flight_data` (one pass over a bag into arrays, FlightBagError for bags that cannot be shown),
`metrics` (rclpy-free figures: legs, speed references, derivative norms, camera angles, framing errors, margins,
what the mission log flagged), `rerun_view`, `report`.
"""
