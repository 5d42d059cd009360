"""ROS 2 message types as CycloneDDS IDL, written from the .msg files (not from our Rust code):
the DDS type names are ROS 2's own (`pkg::msg::dds_::Type_`), topics are `rt/<name>`."""
from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import (array, float32, float64, int8, int32, sequence, uint8, uint16,
                                  uint32)


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class LaserScan(IdlStruct, typename="sensor_msgs::msg::dds_::LaserScan_"):
    header: Header
    angle_min: float32
    angle_max: float32
    angle_increment: float32
    time_increment: float32
    scan_time: float32
    range_min: float32
    range_max: float32
    ranges: sequence[float32]
    intensities: sequence[float32]


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3


@dataclass
class TwistStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    header: Header
    twist: Twist


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header
    pose: Pose


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose
    covariance: array[float64, 36]


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist
    covariance: array[float64, 36]


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3
    rotation: Quaternion


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped]


@dataclass
class NotAScan(IdlStruct, typename="sensor_msgs::msg::dds_::LaserScan_"):
    """Garbage under LaserScan's type name: the bytes do not decode as a LaserScan."""
    junk: int32


# --- Nav2's FollowPath action (nav2_msgs/action/FollowPath, action_msgs, unique_identifier_msgs) --
# An action is three services and two topics. rmw_cyclonedds maps a service onto a request and a
# reply topic whose payload begins with a 16-byte header that the server copies into its reply:
# 8 bytes naming the client, then the request's sequence number, an int64 that rmw_cyclonedds
# writes in the host's byte order. It is written here as the two 4-byte halves ros2-client reads
# it as (`seq_high`, `seq_low`): the same 8 bytes at offset 8, no padding either way.
# Humble's and Jazzy's FollowPath differ in the goal and the result only, under the same type names.


@dataclass
class UUID(IdlStruct, typename="unique_identifier_msgs::msg::dds_::UUID_"):
    uuid: array[uint8, 16] = field(default_factory=lambda: bytes(16))


@dataclass
class GoalInfo(IdlStruct, typename="action_msgs::msg::dds_::GoalInfo_"):
    goal_id: UUID = field(default_factory=UUID)
    stamp: Time = field(default_factory=Time)


@dataclass
class GoalStatus(IdlStruct, typename="action_msgs::msg::dds_::GoalStatus_"):
    goal_info: GoalInfo
    status: int8


@dataclass
class GoalStatusArray(IdlStruct, typename="action_msgs::msg::dds_::GoalStatusArray_"):
    status_list: sequence[GoalStatus]


@dataclass
class Path(IdlStruct, typename="nav_msgs::msg::dds_::Path_"):
    header: Header
    poses: sequence[PoseStamped]


@dataclass
class Empty(IdlStruct, typename="std_msgs::msg::dds_::Empty_"):
    """An empty message: in CDR one byte, the member every generated empty struct gets."""
    structure_needs_at_least_one_member: uint8 = 0


@dataclass
class FollowPathGoalHumble(IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_Goal_"):
    path: Path
    controller_id: str = ""
    goal_checker_id: str = ""


@dataclass
class FollowPathGoalJazzy(IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_Goal_"):
    path: Path
    controller_id: str = ""
    goal_checker_id: str = ""
    progress_checker_id: str = ""


@dataclass
class FollowPathResultHumble(IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_Result_"):
    result: Empty = field(default_factory=Empty)


@dataclass
class FollowPathResultJazzy(IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_Result_"):
    result: Empty = field(default_factory=Empty)
    error_code: uint16 = 0
    error_msg: str = ""


@dataclass
class FollowPathFeedback(IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_Feedback_"):
    distance_to_goal: float32
    speed: float32


@dataclass
class FollowPathFeedbackMessage(IdlStruct,
                                typename="nav2_msgs::action::dds_::FollowPath_FeedbackMessage_"):
    goal_id: UUID
    feedback: FollowPathFeedback


@dataclass
class FollowPathSendGoalRequestHumble(
        IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_SendGoal_Request_"):
    client_guid: array[uint8, 8]
    seq_high: int32
    seq_low: uint32
    goal_id: UUID
    goal: FollowPathGoalHumble


@dataclass
class FollowPathSendGoalRequestJazzy(
        IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_SendGoal_Request_"):
    client_guid: array[uint8, 8]
    seq_high: int32
    seq_low: uint32
    goal_id: UUID
    goal: FollowPathGoalJazzy


@dataclass
class FollowPathSendGoalResponse(
        IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_SendGoal_Response_"):
    client_guid: array[uint8, 8]
    seq_high: int32
    seq_low: uint32
    accepted: bool
    stamp: Time


@dataclass
class FollowPathGetResultRequest(
        IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_GetResult_Request_"):
    client_guid: array[uint8, 8]
    seq_high: int32
    seq_low: uint32
    goal_id: UUID


@dataclass
class FollowPathGetResultResponseHumble(
        IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_GetResult_Response_"):
    client_guid: array[uint8, 8]
    seq_high: int32
    seq_low: uint32
    status: int8
    result: FollowPathResultHumble


@dataclass
class FollowPathGetResultResponseJazzy(
        IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_GetResult_Response_"):
    client_guid: array[uint8, 8]
    seq_high: int32
    seq_low: uint32
    status: int8
    result: FollowPathResultJazzy


@dataclass
class CancelGoalRequest(IdlStruct, typename="action_msgs::srv::dds_::CancelGoal_Request_"):
    """A zero goal id and a zero stamp cancel every goal."""
    client_guid: array[uint8, 8]
    seq_high: int32
    seq_low: uint32
    goal_info: GoalInfo


@dataclass
class CancelGoalResponse(IdlStruct, typename="action_msgs::srv::dds_::CancelGoal_Response_"):
    client_guid: array[uint8, 8]
    seq_high: int32
    seq_low: uint32
    return_code: int8
    goals_canceling: sequence[GoalInfo]
