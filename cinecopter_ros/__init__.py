"""cinecopter_ros: cinematographic quadrotor flight plans on ROS 2 Jazzy (after G. Rousseau, PhD thesis, 2019)."""

__version__ = "0.1.0"
