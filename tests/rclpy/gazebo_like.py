"""A simulator that shares no code with sim_stub, written the way a Gazebo bridge looks to
ROS: an rclpy node that publishes /scan (10 Hz), /odom (30 Hz) and /clock (sim time, 100 Hz),
obeys /cmd_vel, and serves /reset_world (robot back to its start). The world is a square
room with walls at ±half (the shape of sim_stub's `empty`) and optional axis-aligned boxes,
ray cast in closed form. With --map it also publishes what map_server and a localiser
would: /map (nav_msgs/OccupancyGrid at 0.05 m in frame `map`, transient local) and
/tf_static map → odom, odom sitting at --map-offset in the map.

    python gazebo_like.py --domain N [--half 2.0] [--start x,y,yaw] [--box x0,y0,x1,y1 ...]
                          [--map] [--map-offset dx,dy]

Prints `resets N` on every /reset_world call (the tests count them).
"""

import argparse
import math
import time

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


def occupancy_grid(half, boxes, offset, resolution=0.05):
    """The room as map_server would load it from a PGM: 100 on walls and boxes, 0 elsewhere,
    in the map frame, where odom sits at `offset`."""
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
    grid.data = data
    return grid


class GazeboLike:
    def __init__(self, context, half, start, boxes=(), with_map=False, offset=(0.0, 0.0)):
        self.node = rclpy.create_node("gazebo", context=context)
        self.half, self.start, self.boxes = half, start, list(boxes)
        if with_map:
            self.map = self.node.create_publisher(OccupancyGrid, "/map", MAP_QOS)
            self.map.publish(occupancy_grid(half, self.boxes, offset))
            self.tf_static = self.node.create_publisher(TFMessage, "/tf_static", MAP_QOS)
            t = TransformStamped()
            t.header.frame_id, t.child_frame_id = "map", "odom"
            t.transform.translation.x, t.transform.translation.y = offset
            t.transform.rotation.w = 1.0
            self.tf_static.publish(TFMessage(transforms=[t]))
        self.x, self.y, self.yaw = start
        self.v = self.w = 0.0
        self.t0 = time.monotonic()
        self.resets = 0
        self.scan = self.node.create_publisher(LaserScan, "/scan", QoSProfile(depth=5))
        self.odom = self.node.create_publisher(Odometry, "/odom", QoSProfile(depth=5))
        self.clock = self.node.create_publisher(Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.node.create_subscription(Twist, "/cmd_vel", self.on_cmd, 1)
        self.node.create_service(Empty, "/reset_world", self.on_reset)
        self.tick = 0
        self.node.create_timer(1.0 / RATE, self.step)

    def now(self):
        t = time.monotonic() - self.t0
        sec = int(t)
        return sec, int((t - sec) * 1e9)

    def on_cmd(self, msg):
        ok = all(math.isfinite(v) for v in (msg.linear.x, msg.angular.z))
        self.v = max(-MAX_V, min(MAX_V, msg.linear.x)) if ok else 0.0
        self.w = max(-MAX_W, min(MAX_W, msg.angular.z)) if ok else 0.0

    def on_reset(self, request, response):
        self.x, self.y, self.yaw = self.start
        self.v = self.w = 0.0
        self.resets += 1
        print(f"resets {self.resets}", flush=True)
        return response

    def step(self):
        dt = 1.0 / RATE
        margin = 0.105
        self.yaw = math.remainder(self.yaw + self.w * dt, 2 * math.pi)
        nx = self.x + self.v * math.cos(self.yaw) * dt
        ny = self.y + self.v * math.sin(self.yaw) * dt
        # Walls and boxes stop the disc.
        if all(box_distance(nx, ny, b) > margin for b in self.boxes):
            self.x = max(-self.half + margin, min(self.half - margin, nx))
            self.y = max(-self.half + margin, min(self.half - margin, ny))
        self.tick += 1
        sec, nsec = self.now()
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = sec, nsec
        self.clock.publish(clock)
        if self.tick % 3 == 0:
            self.publish_odom(sec, nsec)
        if self.tick % 10 == 0:
            self.publish_scan(sec, nsec)

    def publish_odom(self, sec, nsec):
        o = Odometry()
        o.header.stamp.sec, o.header.stamp.nanosec = sec, nsec
        o.header.frame_id, o.child_frame_id = "odom", "base_footprint"
        o.pose.pose.position.x, o.pose.pose.position.y = self.x, self.y
        o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(self.yaw / 2), math.cos(self.yaw / 2)
        o.twist.twist.linear.x, o.twist.twist.angular.z = self.v, self.w
        self.odom.publish(o)

    def publish_scan(self, sec, nsec):
        s = LaserScan()
        s.header.stamp.sec, s.header.stamp.nanosec = sec, nsec
        s.header.frame_id = "base_scan"
        s.angle_min, s.angle_increment = 0.0, 2 * math.pi / BEAMS
        s.angle_max = s.angle_increment * (BEAMS - 1)
        s.range_min, s.range_max = RANGE_MIN, RANGE_MAX
        s.ranges = [r if r <= RANGE_MAX else math.inf
                    for r in (wall_range(self.x, self.y, self.yaw + i * s.angle_increment, self.half, self.boxes)
                              for i in range(BEAMS))]
        self.scan.publish(s)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--half", type=float, default=2.0)
    ap.add_argument("--start", default="-1.0,-1.0,0.5")
    ap.add_argument("--box", action="append", default=[], help="x0,y0,x1,y1 (repeatable)")
    ap.add_argument("--map", action="store_true", help="publish /map and /tf_static map -> odom")
    ap.add_argument("--map-offset", default="0,0", help="where odom sits in the map frame")
    args = ap.parse_args()
    floats = lambda text: tuple(float(v) for v in text.split(","))  # noqa: E731
    context = Context()
    rclpy.init(context=context, domain_id=args.domain)
    sim = GazeboLike(context, args.half, floats(args.start), [floats(b) for b in args.box], args.map,
                     floats(args.map_offset))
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
