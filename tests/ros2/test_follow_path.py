"""turtlenav-ros2 as Nav2's controller server: its FollowPath action against a CycloneDDS client
that plays Nav2's behaviour tree (rclcpp_action over rmw_cyclonedds: three services and two
topics, written from nav2_msgs, action_msgs and rmw_cyclonedds, not from our Rust code), with the
test as the robot in the loop. Humble's and Jazzy's FollowPath, success, cancel, preemption, bad
paths, TF errors and a robot that cannot move."""
import itertools
import json
import math
import os
import time

import pytest
from cyclonedds.core import Policy, Qos
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import ros2_types as m
from conftest import NODE_RUNNER, PERIOD, RELIABLE, Node, Peer, action_twist, odometry, scan, stamp

# action_msgs/GoalStatus.
ACCEPTED, EXECUTING, CANCELING, SUCCEEDED, CANCELED, ABORTED = 1, 2, 3, 4, 5, 6
ENDS = {SUCCEEDED: "succeeded", CANCELED: "canceled", ABORTED: "aborted"}
# Jazzy's nav2_msgs/action/FollowPath error codes.
NONE, TF_ERROR, INVALID_PATH, FAILED_TO_MAKE_PROGRESS = 0, 102, 103, 105
# The node's defaults (`--goal-tolerance`, `--tf-timeout`).
GOAL_TOLERANCE = 0.25
TF_TIMEOUT = 1.0
# Nav2's behaviour tree gives the goal request 20 ms; the aarch64 node runs emulated.
ACCEPT_WITHIN = 1.0 if NODE_RUNNER else 0.1
# rclcpp's services and action feedback: reliable, volatile, keep last 10 (conftest.RELIABLE);
# the action's status: reliable, transient local, keep last 1.
STATUS = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
             Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
# The static world's square room, nothing in it: its walls' inner faces at +-1.85 m around the
# origin (docs/SPEC.md section 5), where the models were trained. (In a scan that never changes,
# all beams far, the policy does not find its goal.)
ROOM = 1.85
RANGE_MAX = 3.5


def room_scan(x, y, yaw, beams=360):
    """What a LIDAR at (x, y, yaw) sees of the room's walls: counter-clockwise from straight
    ahead, no return (inf) past range_max."""
    ranges = []
    for k in range(beams):
        c, s = math.cos(yaw + 2 * math.pi * k / beams), math.sin(yaw + 2 * math.pi * k / beams)
        wall = min((math.copysign(ROOM, c) - x) / c if abs(c) > 1e-9 else math.inf,
                   (math.copysign(ROOM, s) - y) / s if abs(s) > 1e-9 else math.inf)
        ranges.append(wall if wall <= RANGE_MAX else math.inf)
    return ranges


def quaternion(yaw):
    return m.Quaternion(z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def path(points, frame="odom"):
    """A nav_msgs/Path through `points`, each pose facing the next (as Nav2's planners give)."""
    poses = []
    for k, (x, y) in enumerate(points):
        a, b = (points[k], points[k + 1]) if k + 1 < len(points) else (points[k - 1], points[k])
        yaw = math.atan2(b[1] - a[1], b[0] - a[0]) if len(points) > 1 else 0.0
        poses.append(m.PoseStamped(header=m.Header(stamp=stamp(0.0), frame_id=frame),
                                   pose=m.Pose(position=m.Point(x=x, y=y),
                                               orientation=quaternion(yaw))))
    return m.Path(header=m.Header(stamp=stamp(0.0), frame_id=frame), poses=poses)


def line(start, end, spacing=0.1):
    """Points every `spacing` from `start` to `end`, both included."""
    n = max(1, math.ceil(math.dist(start, end) / spacing))
    return [(start[0] + (end[0] - start[0]) * k / n, start[1] + (end[1] - start[1]) * k / n)
            for k in range(n + 1)]


def length(points):
    return sum(math.dist(a, b) for a, b in zip(points, points[1:]))


def transform(parent, child, x, y, yaw, t):
    return m.TFMessage(transforms=[m.TransformStamped(
        header=m.Header(stamp=stamp(t), frame_id=parent), child_frame_id=child,
        transform=m.Transform(translation=m.Vector3(x=x, y=y), rotation=quaternion(yaw)))])


class BehaviourTree:
    """Nav2's behaviour tree as the FollowPath action's client, as rclcpp_action over
    rmw_cyclonedds is one: three service clients, each a request topic and a reply topic, 8 bytes
    of its own and its own count of requests (1, 2, 3, ...) heading every request, every reply
    matched to its request by the header it copies back. Everything received is kept: replies by
    (service, sequence number), feedback in order, the latest status of each goal, and the node's
    own status (its `follow_path` ends by goal id, its decisions in order)."""

    def __init__(self, dp, distro="jazzy", action="/follow_path"):
        self.distro = distro
        jazzy = distro == "jazzy"
        self.goal_type = m.FollowPathGoalJazzy if jazzy else m.FollowPathGoalHumble
        send_goal = m.FollowPathSendGoalRequestJazzy if jazzy else m.FollowPathSendGoalRequestHumble
        get_result = (m.FollowPathGetResultResponseJazzy if jazzy
                      else m.FollowPathGetResultResponseHumble)
        base = action.strip("/") + "/_action/"

        def service(name, request, reply):
            return (request,
                    DataWriter(dp, Topic(dp, f"rq/{base}{name}Request", request), qos=RELIABLE),
                    DataReader(dp, Topic(dp, f"rr/{base}{name}Reply", reply), qos=RELIABLE),
                    os.urandom(8), itertools.count(1))

        self.services = {
            "send_goal": service("send_goal", send_goal, m.FollowPathSendGoalResponse),
            "cancel_goal": service("cancel_goal", m.CancelGoalRequest, m.CancelGoalResponse),
            "get_result": service("get_result", m.FollowPathGetResultRequest, get_result)}
        self.feedback_reader = DataReader(
            dp, Topic(dp, f"rt/{base}feedback", m.FollowPathFeedbackMessage), qos=RELIABLE)
        self.status_reader = DataReader(dp, Topic(dp, f"rt/{base}status", m.GoalStatusArray),
                                        qos=STATUS)
        # A reader of its own: the robot's peer drains its status reader at every scan.
        self.node_status = DataReader(dp, Topic(dp, "rt/turtlenav/status", m.String),
                                      qos=RELIABLE)
        self.replies = {}
        self.feedback = []
        self.status = {}
        self.ends = {}
        self.decisions = []

    def wait_for_server(self, timeout=20.0):
        """Until the node reads our three requests and writes its three replies, feedback and
        status (rclcpp_action's wait_for_action_server)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if (all(w.get_matched_subscriptions() and r.get_matched_publications()
                    for _, w, r, _, _ in self.services.values())
                    and self.feedback_reader.get_matched_publications()
                    and self.status_reader.get_matched_publications()):
                time.sleep(0.3)  # the node's side of the match settles too
                return
            time.sleep(0.02)
        raise AssertionError("the node's FollowPath action server did not match the client")

    def header(self, service, seq):
        """The header rmw_cyclonedds writes for request `seq`: the service client's 8 bytes,
        then `seq` as an int64 in the host's byte order, little-endian on the robot's Raspberry
        Pi as on a PC: the first 4-byte word is `seq`, the second 0."""
        return dict(client_guid=self.services[service][3], seq_high=seq, seq_low=0)

    def request(self, service, **fields):
        """Writes a request; its sequence number, to find its reply by."""
        request, writer, _, _, sequence = self.services[service]
        seq = next(sequence)
        writer.write(request(**self.header(service, seq), **fields))
        return seq

    def poll(self):
        """Takes everything that has come in."""
        for service, (_, _, reader, guid, _) in self.services.items():
            for reply in reader.take(N=100):
                if bytes(reply.client_guid) == guid:  # else another client's
                    self.replies[(service, reply.seq_high, reply.seq_low)] = reply
        for f in self.feedback_reader.take(N=1000):
            self.feedback.append((bytes(f.goal_id.uuid), f.feedback.distance_to_goal,
                                  f.feedback.speed))
        for array in self.status_reader.take(N=100):
            for s in array.status_list:
                self.status[bytes(s.goal_info.goal_id.uuid)] = s.status
        for s in self.node_status.take(N=1000):
            status = json.loads(s.data)
            if "follow_path" in status:
                end = status["follow_path"]
                self.ends[end["goal_id"].lower()] = end
            if "decision" in status:
                self.decisions.append(status["decision"])

    def reply(self, service, seq):
        """The reply to request `seq`, if it has come."""
        self.poll()
        header = self.header(service, seq)
        return self.replies.get((service, header["seq_high"], header["seq_low"]))

    def wait_reply(self, service, seq, timeout=5.0):
        """The reply to request `seq` and how long it took, or None and `timeout`."""
        sent = time.monotonic()
        while time.monotonic() - sent < timeout:
            reply = self.reply(service, seq)
            if reply is not None:
                return reply, time.monotonic() - sent
            time.sleep(0.002)
        return None, timeout

    def send_goal(self, poses):
        """Sends a path as a new goal, as Nav2's FollowPath node does, and its goal id once the
        node has accepted it, within the behaviour tree's time."""
        goal_id = os.urandom(16)
        ids = dict(controller_id="FollowPath", goal_checker_id="general_goal_checker")
        if self.distro == "jazzy":
            ids["progress_checker_id"] = "progress_checker"
        seq = self.request("send_goal", goal_id=m.UUID(uuid=goal_id),
                           goal=self.goal_type(path=poses, **ids))
        reply, took = self.wait_reply("send_goal", seq)
        assert reply is not None, "the goal request had no answer"
        assert reply.accepted, "the goal was refused"
        assert took < ACCEPT_WITHIN, f"the goal was accepted after {took * 1e3:.0f} ms"
        return goal_id

    def request_result(self, goal_id):
        return self.request("get_result", goal_id=m.UUID(uuid=goal_id))

    def cancel(self, goal_id=bytes(16)):
        """Asks for a goal to be canceled (by default every goal)."""
        return self.request("cancel_goal", goal_info=m.GoalInfo(goal_id=m.UUID(uuid=goal_id)))

    def feedback_of(self, goal_id):
        self.poll()
        return [(d, s) for g, d, s in self.feedback if g == goal_id]

    def end(self, goal_id, timeout=2.0):
        """The node status's `follow_path` end of a goal."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.poll()
            if goal_id.hex() in self.ends:
                return self.ends[goal_id.hex()]
            time.sleep(0.01)
        raise AssertionError(f"no follow_path end for {goal_id.hex()} on the status topic: "
                             f"{self.ends}")

    def decision_after(self, seen, timeout=1.0):
        """The first of the node's decisions after the first `seen`."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.poll()
            if len(self.decisions) > seen:
                return self.decisions[seen]
            time.sleep(0.005)
        raise AssertionError("no decision on the node's status topic")

    def wait_status(self, goal_id, status, timeout=2.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.poll()
            if self.status.get(goal_id) == status:
                return
            time.sleep(0.01)
        raise AssertionError(f"goal {goal_id.hex()}: status {self.status.get(goal_id)}, "
                             f"not {status}")


class Robot:
    """The robot in the loop, in lock-step: each step publishes the odometry (the pose, and the
    speed it drives at) and the scan of the room from there, takes the twist that answers the
    scan and drives it for one period as a unicycle, the stamps one period on. A stuck robot's
    wheels are blocked: its odometry never moves. `real_time` paces the steps one period of wall
    time apart, as a real LIDAR does."""

    def __init__(self, peer, x=0.0, y=0.0, yaw=0.0, t=1.0, stuck=False, real_time=False):
        self.peer = peer
        self.x, self.y, self.yaw, self.t = x, y, yaw, t
        self.v = self.w = 0.0
        self.stuck = stuck
        self.real_time = real_time
        self.next = time.monotonic()
        self.twists = []

    def step(self):
        if self.real_time:
            time.sleep(max(0.0, self.next - time.monotonic()))
            self.next = max(self.next + PERIOD, time.monotonic())
        odom = odometry(self.x, self.y, self.yaw, self.t)
        odom.twist.twist.linear.x = self.v
        odom.twist.twist.angular.z = self.w
        self.peer.odom.write(odom)
        time.sleep(0.01)
        answer, _ = self.peer.answer(scan(room_scan(self.x, self.y, self.yaw), self.t + 0.05))
        assert answer is not None, f"no command answered the scan at {self.t + 0.05:.2f} s"
        v, w, _ = answer
        self.twists.append((v, w))
        if not self.stuck:
            self.drive(v, w, PERIOD)
            self.v, self.w = v, w
        self.t += PERIOD
        return v, w

    def drive(self, v, w, dt):
        if abs(w) < 1e-9:
            self.x += v * dt * math.cos(self.yaw)
            self.y += v * dt * math.sin(self.yaw)
        else:
            self.x += v / w * (math.sin(self.yaw + w * dt) - math.sin(self.yaw))
            self.y -= v / w * (math.cos(self.yaw + w * dt) - math.cos(self.yaw))
        self.yaw += w * dt

    def until(self, done, steps):
        """Steps until `done()` gives something, at most `steps` times; what it gave, or None."""
        for _ in range(steps):
            got = done()
            if got is not None:
                return got
            self.step()
        return done()

    def distance(self, point):
        return math.dist((self.x, self.y), point)


def wait_matched(writer, timeout=5.0):
    end = time.monotonic() + timeout
    while not writer.get_matched_subscriptions():
        assert time.monotonic() < end, "the node does not read the topic"
        time.sleep(0.02)
    time.sleep(0.1)


def assert_stopped(robot, steps=3):
    """The next `steps` answers are all stops."""
    for _ in range(steps):
        v, w = robot.step()
        assert (v, w) == (0.0, 0.0), f"the robot was told to move: {(v, w)}"


def assert_drives(twist):
    twists = [action_twist(a) for a in range(5)]
    assert any(abs(twist[0] - v) < 1e-6 and abs(twist[1] - w) < 1e-6 for v, w in twists), twist


def assert_ended(bt, goal_id, result, status, code=None, says=None):
    """The goal's result (its status; Jazzy's error code and message, Humble's result has none),
    the end the node's status topic gives (the code in both distros) and the action's status."""
    assert result is not None, f"no result for goal {goal_id.hex()}"
    assert result.status == status, (result.status, result.result)
    end = bt.end(goal_id)
    assert end["end"] == ENDS[status], end
    if code is not None:
        assert end["error_code"] == code, end
    if says is not None:
        assert says in end["error_msg"].lower(), end
    if bt.distro == "jazzy":
        if code is not None:
            assert result.result.error_code == code, result.result
        if says is not None:
            assert says in result.result.error_msg.lower(), result.result
    else:
        assert result.result == m.FollowPathResultHumble(), result.result
    bt.wait_status(goal_id, status)


@pytest.fixture
def start(domain):
    """Starts the node with the options given, and gives the robot's peer and the behaviour tree
    once both are matched."""
    nodes = []

    def start(*args, distro="jazzy", action="/follow_path"):
        node = Node(domain, "--twist-stamped", *args)
        nodes.append(node)
        peer = Peer(domain, stamped=True)
        bt = BehaviourTree(peer.dp, distro, action)
        try:
            peer.wait_for_node()
            bt.wait_for_server()
        except AssertionError:
            if not node.alive():
                rc, out = node.wait()
                raise AssertionError(f"the node ended ({rc}): {out}")
            raise
        return peer, bt

    yield start
    for node in nodes:
        node.stop()


@pytest.mark.parametrize("distro,args", [("jazzy", ["--nav2-distro", "jazzy"]),
                                         ("humble", [])])
def test_a_path_is_followed_to_its_end_and_the_robot_stops_there(start, distro, args):
    """A path from the robot to 1.5 m away, poses every 0.1 m: accepted at once and executing,
    one feedback per scan whose distance to the goal falls from the path's length as the robot
    drives and whose speed is the odometry's, SUCCEEDED within the goal tolerance of the last pose
    (Jazzy's code 0; Humble's result is only the Empty, and Humble is the default), then stops."""
    peer, bt = start(*args, distro=distro)
    robot = Robot(peer)
    points = line((0.0, 0.0), (1.45, 0.35))
    goal_id = bt.send_goal(path(points))
    result = bt.request_result(goal_id)
    for _ in range(3):
        assert_drives(robot.step())
    bt.wait_status(goal_id, EXECUTING)
    done = robot.until(lambda: bt.reply("get_result", result), steps=120)
    steps = len(robot.twists)
    assert_ended(bt, goal_id, done, SUCCEEDED, NONE)
    assert robot.distance(points[-1]) < GOAL_TOLERANCE + 0.05, (robot.x, robot.y)
    assert_stopped(robot)
    assert bt.decisions[-1]["reason"] == "goal-reached", bt.decisions[-1]
    feedback = bt.feedback_of(goal_id)
    assert steps - 2 <= len(feedback) <= steps + 1, (len(feedback), steps)
    distances = [d for d, _ in feedback]
    assert abs(distances[0] - length(points)) < 0.2, distances[0]
    assert distances[-1] < GOAL_TOLERANCE + 0.2, distances
    assert all(b < a + 0.05 for a, b in zip(distances, distances[1:])), distances
    speeds = [s for _, s in feedback]
    assert all(0.0 <= s <= 0.16 for s in speeds) and max(speeds) > 0.1, speeds


def test_a_canceled_goal_stops_the_robot(start):
    """Cancel while driving: the cancel reply lists the goal (return code 0), the result is
    CANCELED, and the robot is stopped from then on."""
    peer, bt = start("--nav2-distro", "jazzy")
    robot = Robot(peer)
    goal_id = bt.send_goal(path(line((0.0, 0.0), (1.5, 0.0))))
    result = bt.request_result(goal_id)
    for _ in range(4):
        assert_drives(robot.step())
    cancel = bt.cancel(goal_id)
    canceling = robot.until(lambda: bt.reply("cancel_goal", cancel), steps=10)
    assert canceling is not None, "the cancel request had no answer"
    assert canceling.return_code == 0, canceling
    assert [bytes(g.goal_id.uuid) for g in canceling.goals_canceling] == [goal_id], canceling
    done = robot.until(lambda: bt.reply("get_result", result), steps=10)
    assert_ended(bt, goal_id, done, CANCELED)
    assert_stopped(robot)


def test_a_new_goal_preempts_the_active_one(start):
    """A second goal while the first executes: accepted and followed to SUCCEEDED (its path in
    the empty frame, which is odom); the first ends ABORTED, code 0, for the preemption."""
    peer, bt = start("--nav2-distro", "jazzy")
    robot = Robot(peer)
    first = bt.send_goal(path(line((0.0, 0.0), (1.5, 0.0))))
    first_result = bt.request_result(first)
    for _ in range(4):
        assert_drives(robot.step())
    points = line((robot.x, robot.y), (robot.x + 0.8, robot.y + 0.4))
    second = bt.send_goal(path(points, frame=""))
    second_result = bt.request_result(second)
    done = robot.until(lambda: bt.reply("get_result", first_result), steps=10)
    assert_ended(bt, first, done, ABORTED, NONE, says="preempt")
    done = robot.until(lambda: bt.reply("get_result", second_result), steps=80)
    assert bt.feedback_of(second), "no feedback for the second goal"
    assert_ended(bt, second, done, SUCCEEDED, NONE)
    assert robot.distance(points[-1]) < GOAL_TOLERANCE + 0.05, (robot.x, robot.y)
    assert_stopped(robot)


def test_bad_paths_and_frames_without_a_transform_are_aborted(start):
    """Accepted, then ABORTED with the code: an empty path and a pose with a NaN coordinate
    (INVALID_PATH), a frame no transform names and a `map` whose only `map` -> `odom` is older
    than the TF timeout (TF_ERROR); the robot never moves for them. The same `map` path while
    the transform is fresh is carried through it and followed."""
    peer, bt = start("--nav2-distro", "jazzy")
    tf = DataWriter(peer.dp, Topic(peer.dp, "rt/tf", m.TFMessage), qos=RELIABLE)
    robot = Robot(peer)
    nan = line((0.0, 0.0), (1.0, 0.0))
    nan[4] = (float("nan"), 0.0)
    for poses, code in [(path([]), INVALID_PATH), (path(nan), INVALID_PATH),
                        (path(line((0.0, 0.0), (1.0, 0.0)), frame="nowhere"), TF_ERROR)]:
        goal_id = bt.send_goal(poses)
        result = bt.request_result(goal_id)
        done = robot.until(lambda: bt.reply("get_result", result), steps=10)
        assert_ended(bt, goal_id, done, ABORTED, code)
        assert all(t == (0.0, 0.0) for t in robot.twists), robot.twists
    # odom at (1, 0.5) in map, turned a quarter left: the robot is at map's (1, 0.5), facing +y,
    # and the path from there to (1, 1.5) lies straight ahead, its end at odom's (1, 0). Read
    # as odom's coordinates it would lie 27 degrees left or more.
    wait_matched(tf)
    in_map = path(line((1.0, 0.5), (1.0, 1.5)), frame="map")
    tf.write(transform("map", "odom", 1.0, 0.5, math.pi / 2, robot.t))
    time.sleep(0.05)
    goal_id = bt.send_goal(in_map)
    result = bt.request_result(goal_id)
    seen = len(bt.decisions)
    assert_drives(robot.step())
    decision = bt.decision_after(seen)
    assert abs(decision["goal_bearing"]) < 0.05, decision
    assert_drives(robot.step())
    feedback = bt.feedback_of(goal_id)
    assert feedback and abs(feedback[-1][0] - 1.0) < 0.2, feedback
    cancel = bt.cancel(goal_id)
    assert robot.until(lambda: bt.reply("cancel_goal", cancel), steps=10) is not None
    assert_ended(bt, goal_id, robot.until(lambda: bt.reply("get_result", result), steps=10),
                 CANCELED)
    # The transform, sent once, goes stale.
    time.sleep(TF_TIMEOUT + 0.3)
    robot.twists.clear()
    goal_id = bt.send_goal(in_map)
    result = bt.request_result(goal_id)
    done = robot.until(lambda: bt.reply("get_result", result), steps=10)
    assert_ended(bt, goal_id, done, ABORTED, TF_ERROR)
    assert all(t == (0.0, 0.0) for t in robot.twists), robot.twists


def test_humble_gives_the_code_of_an_aborted_goal_on_the_status_topic(start):
    """Humble's result has no error code: an empty path's INVALID_PATH is on the node's status
    topic, under another action name."""
    peer, bt = start("--nav2-distro", "humble", "--follow-path-action", "/turtlenav/follow_path",
                     distro="humble", action="/turtlenav/follow_path")
    robot = Robot(peer)
    goal_id = bt.send_goal(path([]))
    result = bt.request_result(goal_id)
    done = robot.until(lambda: bt.reply("get_result", result), steps=10)
    assert_ended(bt, goal_id, done, ABORTED, INVALID_PATH)


def test_a_robot_that_makes_no_progress_is_stopped_after_the_patience(start):
    """Wheels blocked against a wall, the odometry never moves: after --progress-patience (2 s of
    the node's wall clock, scans every period in real time) the goal is ABORTED,
    FAILED_TO_MAKE_PROGRESS, and the robot stopped; the feedback meanwhile is the whole path's
    length at the odometry's speed, 0."""
    peer, bt = start("--nav2-distro", "jazzy", "--progress-patience", "2")
    robot = Robot(peer, stuck=True, real_time=True)
    points = line((0.0, 0.0), (1.5, 0.0))
    goal_id = bt.send_goal(path(points))
    accepted = time.monotonic()
    result = bt.request_result(goal_id)
    done = robot.until(lambda: bt.reply("get_result", result), steps=40)
    took = time.monotonic() - accepted
    assert_ended(bt, goal_id, done, ABORTED, FAILED_TO_MAKE_PROGRESS)
    assert 1.9 < took < 6.0, took
    assert_stopped(robot)
    feedback = bt.feedback_of(goal_id)
    assert feedback and all(abs(d - length(points)) < 0.1 and s == 0.0 for d, s in feedback), \
        feedback
