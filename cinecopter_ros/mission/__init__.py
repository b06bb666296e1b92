"""Mission execution: streaming a planned trajectory as flat setpoints, the approach leg, braking to hover."""
