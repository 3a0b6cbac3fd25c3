"""`drive` as Nav2 users command it, from real rclpy: `navigate_to_pose` and `follow_path`
(rclpy's ActionClient, nav2_msgs as tests/rclpy/nav2_msgs defines it), runtime parameters
through rclpy's parameter client, and `speed_limit`, against sim_stub."""

import heapq
import math
import time

from action_msgs.msg import GoalStatus, GoalStatusArray
from action_msgs.srv import CancelGoal
from geometry_msgs.msg import PoseStamped, Twist
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from nav2_msgs.action import FollowPath, NavigateToPose
from nav2_msgs.msg import SpeedLimit
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from rcl_interfaces.msg import ParameterType
from rclpy.action import ActionClient
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from conftest import ROOT
from rclpy_peer import LATCHED, RELIABLE, nodes, random_domain, ros  # noqa: F401

# The paper's policy (a waypoint on the world file's route) and the generalist (a waypoint
# on a route it is given: /map in training, a FollowPath goal's path here).
POLICY = ROOT / "results/table2/ddqn_per_paper"
GENERALIST = ROOT / "results/generalisation-mirror/ddqn_per_gen_mirror"
TOP_SPEED = 0.22  # the paper's action table, m/s
PERIOD = 0.25  # its control period, s


def pose(x, y, frame="odom") -> PoseStamped:
    p = PoseStamped()
    p.header.frame_id = frame
    p.pose.position.x, p.pose.position.y = float(x), float(y)
    p.pose.orientation.w = 1.0
    return p


class Nav2:
    """What nav2_simple_commander does, on rclpy's ActionClient: goals, feedback, results."""

    def __init__(self, r):
        self.r = r
        self.navigate = ActionClient(r.node, NavigateToPose, "/navigate_to_pose")
        self.follow = ActionClient(r.node, FollowPath, "/follow_path")
        assert self.navigate.wait_for_server(timeout_sec=20.0), "no navigate_to_pose server"
        assert self.follow.wait_for_server(timeout_sec=20.0), "no follow_path server"

    def send(self, client, goal, feedback=None):
        """Sends `goal`; the goal handle (accepted or not). Feedback is appended to
        `feedback` as (time, message)."""
        on_feedback = None if feedback is None else (lambda m: feedback.append((time.monotonic(), m.feedback)))
        future = client.send_goal_async(goal, feedback_callback=on_feedback)
        assert self.r.spin_until(future.done, 10.0), "no answer to the goal"
        return future.result()

    def go_to(self, x, y, frame="odom", feedback=None):
        goal = NavigateToPose.Goal()
        goal.pose = pose(x, y, frame)
        goal.behavior_tree = "ignored.xml"
        return self.send(self.navigate, goal, feedback)

    def result(self, handle, timeout=120.0):
        future = handle.get_result_async()
        assert self.r.spin_until(future.done, timeout), "no result in time"
        return future.result()


def episode_goal(r, sim):
    """sim_stub's goal for its first episode (on /episode_goal, where the test remaps it so
    that only the actions give drive goals)."""
    goals = r.collect(PoseStamped, "/episode_goal", LATCHED)
    assert r.spin_until(lambda: goals, 15.0), sim.output()[-2000:]
    return goals[-1].pose.position


def start(nodes, ros, policy=POLICY, world="paper", drive_args=()):
    domain = random_domain()
    sim = nodes("sim_stub", "--world", world, "--mode", "realtime", "--ros-args", "-r", "goal_pose:=/episode_goal",
                domain=domain)
    drive = nodes("learner", "drive", "--checkpoint", policy, *drive_args, domain=domain)
    r = ros(domain, name="nav2_user")
    return sim, drive, r


def moving(cmds, since=0):
    return any(c.linear.x > 0.0 for c in cmds[since:])


def test_navigate_to_pose_feedback_success_preemption_and_cancel(nodes, ros):
    sim, drive, r = start(nodes, ros)
    cmds = r.collect(Twist, "/cmd_vel", RELIABLE)
    odoms = r.collect(Odometry, "/odom", RELIABLE)
    statuses = r.collect(GoalStatusArray, "/navigate_to_pose/_action/status", LATCHED)
    goal = episode_goal(r, sim)
    nav = Nav2(r)

    # A first goal, preempted by the episode's goal: it ends aborted, the new one drives on.
    first = nav.go_to(goal.x * 0.5, goal.y * 0.5)
    assert first.accepted, drive.output()[-2000:]
    assert r.spin_until(lambda: moving(cmds), 15.0), drive.output()[-2000:]
    feedback = []
    second = nav.go_to(goal.x, goal.y, feedback=feedback)
    assert second.accepted
    preempted = nav.result(first, 10.0)
    assert preempted.status == GoalStatus.STATUS_ABORTED, preempted
    assert "preempted" in preempted.result.error_msg

    # The second reaches the goal; its feedback came at 2 Hz or more and shrank.
    done = nav.result(second, 150.0)
    assert done.status == GoalStatus.STATUS_SUCCEEDED, (done, drive.output()[-2000:])
    assert done.result.error_code == NavigateToPose.Result.NONE
    p = odoms[-1].pose.pose.position
    assert math.hypot(p.x - goal.x, p.y - goal.y) < 0.35
    assert len(feedback) >= 4, feedback
    span = feedback[-1][0] - feedback[0][0]
    assert (len(feedback) - 1) / span >= 2.0, f"{len(feedback)} feedback messages in {span:.1f} s"
    distances = [f.distance_remaining for _, f in feedback]
    assert distances[-1] < distances[0] - 0.5 and distances[-1] < 0.6, distances
    last = feedback[-1][1]
    assert last.current_pose.header.frame_id == "odom" and last.navigation_time.sec >= 1
    assert last.number_of_recoveries == 0
    assert r.spin_until(lambda: cmds[-1].linear.x == 0.0 and cmds[-1].angular.z == 0.0, 2.0)

    # Cancel: the robot stops within one control period and the goal ends canceled.
    back = nav.go_to(0.0, 0.0)
    assert back.accepted
    sent = len(cmds)
    assert r.spin_until(lambda: moving(cmds, sent), 15.0), drive.output()[-2000:]
    before_cancel = len(cmds)
    cancel = back.cancel_goal_async()
    asked = time.monotonic()
    assert r.spin_until(cancel.done, 5.0)
    assert cancel.result().return_code == CancelGoal.Response.ERROR_NONE
    assert r.spin_until(lambda: cmds[-1].linear.x == 0.0 and cmds[-1].angular.z == 0.0, 2.0)
    stopped_in = time.monotonic() - asked
    # Within one control period: at most the command already on its way when the cancel
    # arrived precedes the stop (a count, so a loaded machine's delivery delay does not
    # decide it), and the stop is heard well inside a second.
    after = cmds[before_cancel:]
    first_stop = next(i for i, c in enumerate(after) if c.linear.x == 0.0 and c.angular.z == 0.0)
    assert first_stop <= 1, f"{first_stop} commands between the cancel and the stop"
    assert stopped_in < 1.0, f"stopped {stopped_in:.3f} s after the cancel"
    assert nav.result(back, 5.0).status == GoalStatus.STATUS_CANCELED
    sent = len(cmds)
    r.spin_for(1.0)
    assert not moving(cmds, sent), "commands after the cancel"
    # The status topic told every end, as rclpy's client and `ros2 action` read it.
    ends = {(bytes(s.goal_info.goal_id.uuid), s.status) for a in statuses for s in a.status_list}
    for handle, status in [(first, GoalStatus.STATUS_ABORTED), (second, GoalStatus.STATUS_SUCCEEDED),
                           (back, GoalStatus.STATUS_CANCELED)]:
        assert (bytes(handle.goal_id.uuid), status) in ends
    assert drive.proc.poll() is None and sim.proc.poll() is None


def test_bad_goals_end_with_nav2s_error_codes_and_an_inactive_node_rejects(nodes, ros):
    sim, drive, r = start(nodes, ros, drive_args=("--ros-args", "-p", "managed:=true"))
    cmds = r.collect(Twist, "/cmd_vel", RELIABLE)
    change = r.node.create_client(ChangeState, "/learner/change_state")

    def transition(t):
        request = ChangeState.Request()
        request.transition.id = t
        return r.call(change, request, timeout=20.0).success

    episode_goal(r, sim)
    # Unconfigured: no servers yet; inactive: they reject, as Nav2's do.
    assert transition(Transition.TRANSITION_CONFIGURE), drive.output()[-2000:]
    nav = Nav2(r)
    assert not nav.go_to(0.5, 0.5).accepted
    assert transition(Transition.TRANSITION_ACTIVATE)

    # A NaN pose: aborted at once, naming the field.
    nan = nav.go_to(math.nan, 0.0)
    assert nan.accepted
    got = nav.result(nan, 5.0)
    assert got.status == GoalStatus.STATUS_ABORTED and got.result.error_code == NavigateToPose.Result.UNKNOWN
    assert "pose.pose.position" in got.result.error_msg
    # A frame TF does not reach: held (the robot still), then aborted with TF_ERROR.
    nowhere = nav.go_to(0.5, 0.5, frame="nowhere")
    got = nav.result(nowhere, 10.0)
    assert got.status == GoalStatus.STATUS_ABORTED and got.result.error_code == NavigateToPose.Result.TF_ERROR, got
    assert "nowhere" in got.result.error_msg
    assert not moving(cmds), "it drove toward a goal in an unknown frame"
    # A goal the route cannot reach (inside the box at (-1.8, 1.8)): held, then aborted.
    boxed = nav.go_to(-1.8, 1.8)
    got = nav.result(boxed, 10.0)
    assert got.status == GoalStatus.STATUS_ABORTED and got.result.error_code == NavigateToPose.Result.UNKNOWN, got
    assert "free space" in got.result.error_msg, got.result.error_msg
    assert not moving(cmds), "it drove toward a goal in an obstacle"

    # FollowPath: an empty path, another controller, a path in a frame TF does not reach.
    def follow(path, controller=""):
        goal = FollowPath.Goal()
        goal.path, goal.controller_id = path, controller
        handle = nav.send(nav.follow, goal)
        assert handle.accepted
        return nav.result(handle, 10.0)

    empty = Path()
    empty.header.frame_id = "map"
    got = follow(empty)
    assert got.result.error_code == FollowPath.Result.INVALID_PATH and "empty" in got.result.error_msg, got
    path = Path()
    path.header.frame_id = "map"
    path.poses = [pose(0.0, 0.0, "map"), pose(0.5, 0.0, "map")]
    got = follow(path, "DWB")
    assert got.result.error_code == FollowPath.Result.INVALID_CONTROLLER and "DWB" in got.result.error_msg, got
    path.header.frame_id = "nowhere"
    got = follow(path, "FollowPath")
    assert got.status == GoalStatus.STATUS_ABORTED and got.result.error_code == FollowPath.Result.TF_ERROR, got
    assert not moving(cmds)
    assert drive.proc.poll() is None, "the node keeps running"
    # Deactivating ends the goal being driven to.
    going = nav.go_to(0.6, 0.3)
    assert going.accepted
    assert r.spin_until(lambda: moving(cmds), 15.0), drive.output()[-2000:]
    assert transition(Transition.TRANSITION_DEACTIVATE)
    got = nav.result(going, 5.0)
    assert got.status == GoalStatus.STATUS_ABORTED and "deactivated" in got.result.error_msg


def astar(grid: OccupancyGrid, start, goal, clearance=0.2):
    """A planner nobody here wrote into drive: 8-connected A* on the occupancy grid, cells
    within `clearance` of an occupied one blocked; the path in the grid's frame."""
    info = grid.info
    res, w, h = info.resolution, info.width, info.height
    ox, oy = info.origin.position.x, info.origin.position.y
    occupied = [i for i, v in enumerate(grid.data) if v > 50 or v < 0]
    blocked = bytearray(w * h)
    reach = int(math.ceil(clearance / res))
    for i in occupied:
        cx, cy = i % w, i // w
        for dy in range(-reach, reach + 1):
            for dx in range(-reach, reach + 1):
                x, y = cx + dx, cy + dy
                if 0 <= x < w and 0 <= y < h and dx * dx + dy * dy <= reach * reach:
                    blocked[y * w + x] = 1
    cell = lambda p: (int((p[0] - ox) / res), int((p[1] - oy) / res))  # noqa: E731
    s, g = cell(start), cell(goal)
    for c in (s, g):
        blocked[c[1] * w + c[0]] = 0
    frontier, came, cost = [(0.0, s)], {s: None}, {s: 0.0}
    while frontier:
        _, c = heapq.heappop(frontier)
        if c == g:
            break
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                n = (c[0] + dx, c[1] + dy)
                if (dx or dy) and 0 <= n[0] < w and 0 <= n[1] < h and not blocked[n[1] * w + n[0]]:
                    new = cost[c] + math.hypot(dx, dy)
                    if new < cost.get(n, math.inf):
                        cost[n], came[n] = new, c
                        heapq.heappush(frontier, (new + math.hypot(g[0] - n[0], g[1] - n[1]), n))
    assert g in came, "no path on the map"
    cells, c = [], g
    while c is not None:
        cells.append(c)
        c = came[c]
    path = Path()
    path.header.frame_id = grid.header.frame_id
    path.poses = [pose(ox + (x + 0.5) * res, oy + (y + 0.5) * res, grid.header.frame_id) for x, y in reversed(cells)]
    return path


def test_follow_path_drives_an_rclpy_planners_path_and_a_new_path_replaces_it(nodes, ros):
    sim, drive, r = start(nodes, ros, policy=GENERALIST)
    maps = r.collect(OccupancyGrid, "/map", LATCHED)
    odoms = r.collect(Odometry, "/odom", RELIABLE)
    goal = episode_goal(r, sim)
    assert r.spin_until(lambda: maps and odoms, 15.0), sim.output()[-2000:]
    here = odoms[-1].pose.pose.position
    path = astar(maps[-1], (here.x, here.y), (goal.x, goal.y))
    nav = Nav2(r)
    request = FollowPath.Goal()
    request.path, request.controller_id, request.goal_checker_id = path, "FollowPath", "general_goal_checker"
    feedback = []
    first = nav.send(nav.follow, request, feedback)
    assert first.accepted
    assert r.spin_until(lambda: len(feedback) >= 10, 20.0), drive.output()[-2000:]
    # The planner plans again from where the robot is: the new path replaces the old one,
    # which ends aborted; the robot drives on along the new one.
    here = odoms[-1].pose.pose.position
    request.path = astar(maps[-1], (here.x, here.y), (goal.x, goal.y))
    second = nav.send(nav.follow, request, feedback)
    assert second.accepted
    assert nav.result(first, 10.0).status == GoalStatus.STATUS_ABORTED
    done = nav.result(second, 150.0)
    assert done.status == GoalStatus.STATUS_SUCCEEDED, (done, drive.output()[-3000:])
    p = odoms[-1].pose.pose.position
    assert math.hypot(p.x - goal.x, p.y - goal.y) < 0.35
    distances = [f.distance_to_goal for _, f in feedback]
    assert distances[-1] < distances[0] - 0.5, distances
    assert max(f.speed for _, f in feedback) > 0.05


def test_parameters_change_while_driving_and_speed_limit_scales_the_commands(nodes, ros):
    sim, drive, r = start(nodes, ros)
    cmds = r.collect(Twist, "/cmd_vel", RELIABLE)
    goal = episode_goal(r, sim)
    params = AsyncParameterClient(r.node, "learner")
    assert params.wait_for_services(timeout_sec=20.0)

    def call(future):
        assert r.spin_until(future.done, 10.0)
        return future.result()

    names = call(params.list_parameters()).result.names
    assert {"speed_scale", "shield.margin", "observation.waypoint_lookahead", "observation.sectors"} <= set(names)
    values = call(params.get_parameters(["observation.sectors", "speed_scale"])).values
    assert (values[0].type, values[0].integer_value) == (ParameterType.PARAMETER_INTEGER, 15)
    assert values[1].double_value == 1.0

    # The layout is refused with the reason; a value out of range too; both stay.
    refused = call(params.set_parameters([Parameter("observation.sectors", value=30)])).results[0]
    assert not refused.successful and "checkpoint's layout" in refused.reason, refused
    refused = call(params.set_parameters([Parameter("speed_scale", value=1.5)])).results[0]
    assert not refused.successful and "(0, 1]" in refused.reason, refused

    nav = Nav2(r)
    going = nav.go_to(goal.x, goal.y)
    assert going.accepted
    assert r.spin_until(lambda: moving(cmds), 15.0), drive.output()[-2000:]

    def fastest_over(seconds):
        since = len(cmds)
        r.spin_for(seconds)
        return max((abs(c.linear.x) for c in cmds[since:]), default=0.0), cmds[since:]

    # speed_scale 0.5, live: no command above half the top speed.
    assert call(params.set_parameters([Parameter("speed_scale", value=0.5)])).results[0].successful
    r.spin_for(2 * PERIOD)
    fastest, window = fastest_over(4.0)
    assert window and fastest <= 0.5 * TOP_SPEED + 1e-6, fastest
    # A SpeedLimit below it wins: 25 % of the top speed, then 0.033 m/s absolute.
    limit_pub = r.node.create_publisher(SpeedLimit, "/speed_limit", RELIABLE)
    assert r.wait_for_subscribers(limit_pub, 10.0)

    def limit(percentage, value, ratio):
        # Until drive says it took it: rclpy sees the match as soon as its writer knows our
        # reader, and our reader may learn of the new writer a second or more later (what
        # was written before is then lost or late), so the limit goes out again, as a speed
        # filter's does while the robot is in a zone.
        said = f"speed limit ratio={ratio}"
        before = drive.output().count(said)
        for _ in range(50):
            limit_pub.publish(SpeedLimit(percentage=percentage, speed_limit=value))
            if r.spin_until(lambda: drive.output().count(said) > before, 0.2):
                return
        raise AssertionError(f"drive never took the limit {value} ({said!r}): {drive.output()[-1500:]}")

    for percentage, value, ratio in [(True, 25.0, 0.25), (False, 0.033, 0.15)]:
        limit(percentage, value, ratio)
        # The command on its way when the limit came may still arrive.
        r.spin_for(PERIOD + 0.05)
        fastest, window = fastest_over(4.0)
        cap = ratio * TOP_SPEED
        assert window and 0.0 < fastest <= cap + 1e-6, (percentage, value, fastest,
                                                          [(c.linear.x, c.angular.z) for c in window][:20])
    # Lifted, and back to full scale: the policy's own speeds again, and it gets there.
    limit(True, 0.0, 0.5)
    assert call(params.set_parameters([Parameter("speed_scale", value=1.0)])).results[0].successful
    assert r.spin_until(lambda: any(c.linear.x > 0.5 * TOP_SPEED + 1e-6 for c in cmds[-20:]), 20.0)
    done = nav.result(going, 150.0)
    assert done.status == GoalStatus.STATUS_SUCCEEDED, (done, drive.output()[-3000:])
