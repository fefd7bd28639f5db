# The answer to one trajectory request (a nav_msgs/msg/Path on the timed-path or the untimed-path
# topic), published by tclf on its results topic. A sender matches it to its request by
# request_stamp (the request's header.stamp) and request_kind.
#
# This file is the source of tclf_msgs/msg/TrajectoryRequestResult: build it in a ROS 2
# workspace to subscribe with rclcpp or rclpy (docs/ros2.md); firmware/ros2/idl holds the same
# type in the DDS form (tools/ros2/check_idl.py keeps the two identical).

uint8 KIND_TIMED = 1
uint8 KIND_UNTIMED = 2

# stamp: when tclf decided; frame_id: the map frame the request was given in.
std_msgs/Header header
# header.stamp of the request Path.
builtin_interfaces/Time request_stamp
# Requests tclf has received on either path topic, counting this one (1, 2, ...).
uint32 request_seq
# The firmware's number of the accepted reference; 0 when refused.
uint32 trajectory_id
# KIND_TIMED or KIND_UNTIMED.
uint8 request_kind
bool accepted
# Why it was refused (0 when accepted): tclf's reference refusal reason (docs/ros2.md).
uint8 reason_code
# The reason's name, e.g. "too_many_points".
string reason
# What was wrong and what to do about it, for a person.
string message
