"""ros/cdr.py: the rosbags-decoded messages of the raw 100 Hz subscriptions carry what rclpy's messages carry."""
import math

from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from cinecopter_msgs.msg import CameraReference, FlatSetpoint, HeadingReference
from cinecopter_ros.ros.cdr import decoder, type_name
from cinecopter_ros.ros.stamps import stamp_seconds, time_msg, to_time_msg


def test_decoded_custom_and_standard_messages_match_the_rclpy_ones():
    flat = FlatSetpoint(plan_id="plan-0007", trajectory_time=12.25, heading=-2.5, heading_rate=0.125)
    flat.header.stamp, flat.header.frame_id = Time(sec=41, nanosec=990_000_000), "map"
    flat.position.x, flat.velocity.y, flat.acceleration.z, flat.jerk.x, flat.snap.y = 1.5, -2.0, 0.25, 3.0, -0.5
    d = decoder(FlatSetpoint)(serialize_message(flat))
    assert (d.plan_id, d.trajectory_time, d.heading, d.heading_rate) == ("plan-0007", 12.25, -2.5, 0.125)
    assert (d.header.stamp.sec, d.header.stamp.nanosec, d.header.frame_id) == (41, 990_000_000, "map")
    assert (d.position.x, d.velocity.y, d.acceleration.z, d.jerk.x, d.snap.y) == (1.5, -2.0, 0.25, 3.0, -0.5)

    head = HeadingReference(heading=0.5, yaw_rate=-0.1, yaw_acceleration=0.02, feedforward=1.0)
    d = decoder(HeadingReference)(serialize_message(head))
    assert (d.heading, d.yaw_rate, d.yaw_acceleration, d.feedforward) == (0.5, -0.1, 0.02, 1.0)

    cam = CameraReference(zoom=2.5, zoom_rate=0.1)
    cam.orientation.x, cam.orientation.w = math.sqrt(0.5), math.sqrt(0.5)
    d = decoder(CameraReference)(serialize_message(cam))
    assert (d.zoom, d.zoom_rate, d.orientation.x, d.orientation.w) == (2.5, 0.1, math.sqrt(0.5), math.sqrt(0.5))

    odom = Odometry(child_frame_id="base_link")
    odom.pose.pose.position.z, odom.twist.twist.angular.z = 4.0, 0.3
    d = decoder(Odometry)(serialize_message(odom))
    assert (d.child_frame_id, d.pose.pose.position.z, d.twist.twist.angular.z) == ("base_link", 4.0, 0.3)

    d = decoder(Clock)(serialize_message(Clock(clock=Time(sec=7, nanosec=10_000_000))))
    t = to_time_msg(d.clock)
    assert isinstance(t, Time) and (t.sec, t.nanosec) == (7, 10_000_000)
    assert to_time_msg(t) is t
    assert type_name(FlatSetpoint) == "cinecopter_msgs/msg/FlatSetpoint"


def test_stamps_round_to_the_nanosecond_and_carry_into_seconds():
    t = time_msg(12.25)
    assert (t.sec, t.nanosec) == (12, 250_000_000) and stamp_seconds(t) == 12.25
    t = time_msg(2.9999999999)  # the fraction rounds up to a whole second
    assert (t.sec, t.nanosec) == (3, 0)
    t = time_msg(-0.5)
    assert (t.sec, t.nanosec) == (-1, 500_000_000)
