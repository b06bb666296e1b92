"""Simulated quadrotor, gimbal and autopilot of thesis ch. 2 (no rclpy): see quadrotor, controller, gimbal, simulator."""
