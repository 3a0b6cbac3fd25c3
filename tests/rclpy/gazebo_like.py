"""A simulator that shares no code with sim_stub, written the way a Gazebo bridge looks to
ROS: an rclpy node that publishes /scan (10 Hz), /odom (30 Hz), /clock (sim time, 100 Hz) and
/ground_truth (the true pose in the world, as Gazebo's p3d plugin does), obeys /cmd_vel, and
serves /reset_world (robot back to its start). The world is a square room with walls at
±half (the shape of sim_stub's `empty`) and optional axis-aligned boxes, ray cast in closed
form. With --map it also publishes what map_server and a localiser would: /map
(nav_msgs/OccupancyGrid at 0.05 m in frame `map`, transient local, stamped when published)
and map → odom, odom sitting at --map-offset in the map.

None of sim_stub's assumptions hold unless asked: --mount puts the lidar off the centre
(published as base_footprint → base_scan on /tf_static, as robot_state_publisher does);
--rtf runs sim time faster than wall time; --map-every republishes the map with a change, as
slam_toolbox does; --drift makes odometry drift off the world, with map → odom on /tf
correcting it, as AMCL does; --wheel-max clips each wheel as a TurtleBot3's firmware does;
--specks N puts N single-beam returns at 0.125 m (inside the learner's 0.13 m collision rule) in every scan, each at a random beam, no two
within 5 beams of each other (dust, rain, a glint: what laser_filters' speckle filter removes).

    python gazebo_like.py --domain N [--half 2.0] [--start x,y,yaw] [--box x0,y0,x1,y1 ...]
                          [--map] [--map-offset dx,dy] [--map-every S] [--drift vx,vy]
                          [--mount x,y,yaw] [--rtf F] [--wheel-max V] [--specks N]

Prints `resets N contacts M` on every /reset_world call (the tests count them; a contact is a
step the walls or a box stopped the disc).
"""

import argparse
import math
import random

import rclpy
from geometry_msgs.msg import TransformStamped, Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_srvs.srv import Empty
from tf2_msgs.msg import TFMessage

BEAMS, RANGE_MIN, RANGE_MAX = 360, 0.12, 3.5
MAX_V, MAX_W = 0.22, 2.84
WHEEL_SEPARATION = 0.160
RATE = 100.0


def wall_range(x, y, angle, half, boxes=()):
    """Distance from (x, y) along `angle` to the square's walls or the nearest box."""
    dx, dy = math.cos(angle), math.sin(angle)
    best = math.inf
    for d, p in ((dx, x), (dy, y)):
        if abs(d) > 1e-12:
            best = min(best, ((half if d > 0 else -half) - p) / d)
    for x0, y0, x1, y1 in boxes:
        # Slabs: the ray is inside the box between the largest entry and smallest exit.
        enter, leave = -math.inf, math.inf
        for d, p, lo, hi in ((dx, x, x0, x1), (dy, y, y0, y1)):
            if abs(d) < 1e-12:
                if not lo <= p <= hi:
                    enter, leave = math.inf, -math.inf
                continue
            a, b = (lo - p) / d, (hi - p) / d
            enter, leave = max(enter, min(a, b)), min(leave, max(a, b))
        if enter <= leave and enter > 0:
            best = min(best, enter)
    return best


def box_distance(x, y, box):
    x0, y0, x1, y1 = box
    return math.hypot(max(x0 - x, 0.0, x - x1), max(y0 - y, 0.0, y - y1))


MAP_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def occupancy_grid(half, boxes, offset, resolution=0.05, marks=0):
    """The room as map_server would load it from a PGM: 100 on walls and boxes, 0 elsewhere,
    in the map frame, where odom sits at `offset`. `marks` cells of the outer wall's corner
    read unknown (-1): what changes from one republished map to the next."""
    n = int(round(2 * half / resolution)) + 2  # one cell of wall all round
    grid = OccupancyGrid()
    grid.header.frame_id = "map"
    grid.info.resolution = resolution
    grid.info.width = grid.info.height = n
    grid.info.origin.position.x = -half - resolution + offset[0]
    grid.info.origin.position.y = -half - resolution + offset[1]
    grid.info.origin.orientation.w = 1.0
    data = []
    for j in range(n):
        for i in range(n):
            # The cell centre in odom coordinates (the world's).
            x = -half - resolution + (i + 0.5) * resolution
            y = -half - resolution + (j + 0.5) * resolution
            inside = abs(x) < half and abs(y) < half
            hit = not inside or any(box_distance(x, y, b) <= resolution / 2 for b in boxes)
            data.append(100 if hit else 0)
    for k in range(min(marks, n)):
        data[k] = -1
    grid.data = data
    return grid


def transform(parent, child, x, y, yaw, stamp=None):
    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = parent, child
    if stamp is not None:
        t.header.stamp.sec, t.header.stamp.nanosec = stamp
    t.transform.translation.x, t.transform.translation.y = x, y
    t.transform.rotation.z, t.transform.rotation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return t


class GazeboLike:
    def __init__(self, context, half, start, boxes=(), with_map=False, offset=(0.0, 0.0), mount=(0.0, 0.0, 0.0),
                 rtf=1.0, map_every=0.0, drift=(0.0, 0.0), wheel_max=math.inf, specks=0):
        self.node = rclpy.create_node("gazebo", context=context)
        self.half, self.start, self.boxes = half, start, list(boxes)
        self.with_map, self.offset, self.mount = with_map, offset, mount
        self.map_every, self.drift, self.wheel_max = map_every, drift, wheel_max
        self.specks, self.rng = specks, random.Random(0)
        self.x, self.y, self.yaw = start
        self.v = self.w = 0.0
        self.tick = 0
        self.resets = self.contacts = 0
        # All static frames in one message, as tf2's StaticTransformBroadcaster sends them
        # (a late joiner gets the last message only).
        static = []
        if mount != (0.0, 0.0, 0.0):
            static.append(transform("base_footprint", "base_scan", *mount))
        if with_map:
            self.map = self.node.create_publisher(OccupancyGrid, "/map", MAP_QOS)
            self.maps = 0
            self.publish_map()
            if drift == (0.0, 0.0):
                static.append(transform("map", "odom", offset[0], offset[1], 0.0))
        if static:
            self.tf_static = self.node.create_publisher(TFMessage, "/tf_static", MAP_QOS)
            self.tf_static.publish(TFMessage(transforms=static))
        self.tf = self.node.create_publisher(TFMessage, "/tf", QoSProfile(depth=100))
        self.scan = self.node.create_publisher(LaserScan, "/scan", QoSProfile(depth=5))
        self.odom = self.node.create_publisher(Odometry, "/odom", QoSProfile(depth=5))
        self.clock = self.node.create_publisher(Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.node.create_subscription(Twist, "/cmd_vel", self.on_cmd, 1)
        self.truth = self.node.create_publisher(Odometry, "/ground_truth", QoSProfile(depth=5))
        self.node.create_service(Empty, "/reset_world", self.on_reset)
        # Each tick is 1/RATE of sim time; at a real-time factor they come that much faster.
        self.node.create_timer(1.0 / (RATE * rtf), self.step)

    def now(self):
        """Sim time: the ticks stepped so far (wall time plays no part)."""
        ns = self.tick * 10_000_000
        return ns // 1_000_000_000, ns % 1_000_000_000

    def sim_seconds(self):
        return self.tick / RATE

    def publish_map(self):
        self.maps += 1
        grid = occupancy_grid(self.half, self.boxes, self.offset, marks=self.maps % 7)
        grid.header.stamp.sec, grid.header.stamp.nanosec = self.now()
        self.map.publish(grid)

    def on_cmd(self, msg):
        ok = all(math.isfinite(v) for v in (msg.linear.x, msg.angular.z))
        v = max(-MAX_V, min(MAX_V, msg.linear.x)) if ok else 0.0
        w = max(-MAX_W, min(MAX_W, msg.angular.z)) if ok else 0.0
        # The firmware clips each wheel on its own.
        left = max(-self.wheel_max, min(self.wheel_max, v - w * WHEEL_SEPARATION / 2))
        right = max(-self.wheel_max, min(self.wheel_max, v + w * WHEEL_SEPARATION / 2))
        self.v, self.w = (left + right) / 2, (right - left) / WHEEL_SEPARATION

    def on_reset(self, request, response):
        self.x, self.y, self.yaw = self.start
        self.v = self.w = 0.0
        self.resets += 1
        print(f"resets {self.resets} contacts {self.contacts}", flush=True)
        return response

    def step(self):
        dt = 1.0 / RATE
        margin = 0.105
        self.yaw = math.remainder(self.yaw + self.w * dt, 2 * math.pi)
        nx = self.x + self.v * math.cos(self.yaw) * dt
        ny = self.y + self.v * math.sin(self.yaw) * dt
        # Walls and boxes stop the disc.
        if all(box_distance(nx, ny, b) > margin for b in self.boxes):
            cx = max(-self.half + margin, min(self.half - margin, nx))
            cy = max(-self.half + margin, min(self.half - margin, ny))
            if (cx, cy) != (nx, ny):
                self.contacts += 1
            self.x, self.y = cx, cy
        else:
            self.contacts += 1
        self.tick += 1
        sec, nsec = self.now()
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = sec, nsec
        self.clock.publish(clock)
        if self.tick % 3 == 0:
            self.publish_odom(sec, nsec)
        if self.tick % 10 == 0:
            self.publish_scan(sec, nsec)
        if self.with_map and self.map_every > 0 and self.tick % max(1, round(self.map_every * RATE)) == 0:
            self.publish_map()

    def publish_odom(self, sec, nsec):
        # Odometry measures in odom, which drifts off the world; the localiser's map → odom
        # (at the odometry's stamp) says where it went.
        t = self.sim_seconds()
        dx, dy = self.drift[0] * t, self.drift[1] * t
        o = Odometry()
        o.header.stamp.sec, o.header.stamp.nanosec = sec, nsec
        o.header.frame_id, o.child_frame_id = "odom", "base_footprint"
        o.pose.pose.position.x, o.pose.pose.position.y = self.x - dx, self.y - dy
        o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(self.yaw / 2), math.cos(self.yaw / 2)
        o.twist.twist.linear.x, o.twist.twist.angular.z = self.v, self.w
        self.odom.publish(o)
        if self.with_map and self.drift != (0.0, 0.0):
            ox, oy = self.offset[0] + dx, self.offset[1] + dy
            self.tf.publish(TFMessage(transforms=[transform("map", "odom", ox, oy, 0.0, (sec, nsec))]))
        truth = Odometry()
        truth.header.stamp = o.header.stamp
        truth.header.frame_id, truth.child_frame_id = "world", "base_footprint"
        truth.pose.pose.position.x, truth.pose.pose.position.y = self.x, self.y
        truth.pose.pose.orientation = o.pose.pose.orientation
        self.truth.publish(truth)

    def publish_scan(self, sec, nsec):
        # The lidar at its mount: lidar_in_world = world_from_robot * mount.
        mx, my, myaw = self.mount
        c, s_ = math.cos(self.yaw), math.sin(self.yaw)
        lx, ly = self.x + c * mx - s_ * my, self.y + s_ * mx + c * my
        s = LaserScan()
        s.header.stamp.sec, s.header.stamp.nanosec = sec, nsec
        s.header.frame_id = "base_scan"
        s.angle_min, s.angle_increment = 0.0, 2 * math.pi / BEAMS
        s.angle_max = s.angle_increment * (BEAMS - 1)
        s.range_min, s.range_max = RANGE_MIN, RANGE_MAX
        ranges = (wall_range(lx, ly, self.yaw + myaw + i * s.angle_increment, self.half, self.boxes)
                  for i in range(BEAMS))
        ranges = [math.inf if r > RANGE_MAX else -math.inf if r < RANGE_MIN else r for r in ranges]
        # Specks: one beam in each of N equal arcs, away from the arc's ends.
        arc = BEAMS // max(self.specks, 1)
        for k in range(self.specks):
            ranges[k * arc + self.rng.randrange(3, arc - 2)] = 0.125
        s.ranges = ranges
        self.scan.publish(s)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--half", type=float, default=2.0)
    ap.add_argument("--start", default="-1.0,-1.0,0.5")
    ap.add_argument("--box", action="append", default=[], help="x0,y0,x1,y1 (repeatable)")
    ap.add_argument("--map", action="store_true", help="publish /map and /tf_static map -> odom")
    ap.add_argument("--map-offset", default="0,0", help="where odom sits in the map frame")
    ap.add_argument("--map-every", type=float, default=0.0, help="republish the map, changed, every S sim seconds")
    ap.add_argument("--drift", default="0,0", help="odometry drift off the world, m/s (map -> odom on /tf)")
    ap.add_argument("--mount", default="0,0,0", help="the lidar's x,y,yaw in base_footprint")
    ap.add_argument("--rtf", type=float, default=1.0, help="sim seconds per wall second")
    ap.add_argument("--wheel-max", type=float, default=math.inf, help="each wheel's top rim speed, m/s")
    ap.add_argument("--specks", type=int, default=0, help="single-beam returns at 0.125 m in every scan")
    args = ap.parse_args()
    floats = lambda text: tuple(float(v) for v in text.split(","))  # noqa: E731
    context = Context()
    rclpy.init(context=context, domain_id=args.domain)
    sim = GazeboLike(context, args.half, floats(args.start), [floats(b) for b in args.box], args.map,
                     floats(args.map_offset), floats(args.mount), args.rtf, args.map_every, floats(args.drift),
                     args.wheel_max, args.specks)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(sim.node)
    print("gazebo_like ready", flush=True)
    try:
        executor.spin()
    except KeyboardInterrupt:
        pass
    finally:
        executor.shutdown()
        sim.node.destroy_node()
        rclpy.try_shutdown(context=context)


if __name__ == "__main__":
    main()
