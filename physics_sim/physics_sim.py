"""pernav's physics simulator: any pernav world in MuJoCo, with a TurtleBot3-burger-like robot
on torque-limited wheel motors, served over ROS 2 the way Gazebo serves a robot.

It shares none of sim_stub's assumptions: the robot is a rigid body on two velocity-controlled
wheels and a caster, with friction, inertia and a motor that lags; its odometry integrates the
wheel joints, so it slips and drifts as encoders do; its lidar sits at the TurtleBot3's URDF
mount (3.2 cm behind the centre, 17.2 cm up) and is ray cast by MuJoCo with the LDS-01's
noise; each wheel is clipped to its top speed, as the TurtleBot3's firmware does; the map
is a map_server's, published once at start; time is the simulator's own (`/clock`).

Topics: /scan, /odom, /tf (odom -> base_footprint, and map -> odom from the true pose as a
localiser would), /tf_static (base_footprint -> base_scan, base_footprint -> base_link),
/clock, /map (transient local, once), /goal_pose (each episode's goal, transient local),
/cmd_vel in, ~/truth (nav_msgs/Odometry: the true pose in the world) and, in a world with
movers, ~/movers (geometry_msgs/PoseArray: every mover's true position with each scan, map
frame, the scan's stamp).

Movers: path movers walk their paths back and forth (sim_stub's phases); agents walk to goals
of their own, drawn from this simulator's map with its own random stream, and steer by
sampling velocities (not sim_stub's social force; see AGENT_HEADINGS), yielding to the robot
unless the world says `sees_robot: false`.
Services: /reset_world, /reset_simulation (std_srvs/Empty, as Gazebo's), /pause_physics and
/unpause_physics (gazebo_ros's world control), ~/reset_episode (pernav_msgs/ResetEpisode:
sim_stub's seeded trials, the same starts, goals and mover phases as sim_stub's for a seed).
Topic ~/step_physics (std_msgs/UInt32): step N physics steps while paused.

Modes: `realtime` runs physics at --rtf times wall time; `stepped` is paused and each /cmd_vel
advances one --control-period of sim time, then publishes scan and odometry of that instant
(what `learner train --transport ros2` in lockstep mode expects), so training runs as fast as
the physics does.

Every episode ends with a line `truth {json}` on stdout (episode, contacts, true final
distance to the goal, true path length, sim duration), read by the transfer benchmark.

Run it with scripts/physics-sim (which sets up its Python environment).
"""

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import yaml

import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, PoseArray, PoseStamped, TransformStamped, Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_msgs.msg import UInt32
from std_srvs.srv import Empty
from tf2_msgs.msg import TFMessage

try:
    from pernav_msgs.srv import ResetEpisode
except ImportError:  # a ROS environment without pernav_msgs: Gazebo's resets only
    ResetEpisode = None

ROOT = Path(__file__).resolve().parent.parent

# The TurtleBot3 burger (turtlebot3_description, ROBOTIS e-manual), as far as it matters here.
WHEEL_RADIUS = 0.033
WHEEL_SEPARATION = 0.160
WHEEL_WIDTH = 0.018
BODY_MASS = 0.8  # kg, chassis with battery and boards (1 kg in all with the wheels)
# Most of that mass (battery, boards, plates) sits behind the axle, over the caster, as in
# turtlebot3_burger.urdf's base_link (x = -0.032 m): with it on the axle the robot tips
# forward onto the chassis's rim whenever it brakes or turns, and its wheels leave the floor.
BALLAST_MASS, BALLAST_X = 0.6, -0.032
WHEEL_MASS = 0.1
LIDAR_MOUNT = (-0.032, 0.0, 0.172)  # base_footprint -> base_scan
CASTER_X = -0.081
MAX_LINEAR, MAX_ANGULAR = 0.22, 2.84  # the body limits cmd_vel is clamped to
# The wheel motors (Dynamixel XL430-W250 behind its gear train): a PI velocity loop, as the
# Dynamixel's own, with a torque limit and the rotor's inertia seen at the wheel, which give
# the command a lag (about 50 ms to 63 % of a step).
MOTOR_GAIN = 0.08  # N m per rad/s of speed error
MOTOR_INTEGRAL = 0.15  # N m per rad of accumulated speed error
MOTOR_TORQUE = 0.5  # N m
ROTOR_INERTIA = 0.004  # kg m^2 at the wheel
WHEEL_FRICTION = 1.0
PHYSICS_DT = 0.002  # s
# LDS-01: 360 beams, 0.12-3.5 m, 5 Hz, +-15 mm under 0.5 m and +-5 % beyond (its datasheet).
BEAMS, RANGE_MIN, RANGE_MAX, SCAN_RATE = 360, 0.12, 3.5, 5.0
ODOM_RATE, CLOCK_RATE, TF_RATE = 30.0, 100.0, 30.0
WALL_HEIGHT, WALL_THICKNESS = 0.5, 0.01
MOVER_GAP = 1e-3  # a yielding mover turns back this far from the robot, as sim_stub's
MAP_RESOLUTION = 0.05

RELIABLE = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


class WorldError(Exception):
    """A world that cannot be served: what and why."""


def sim_stub_binary(given=None):
    for candidate in (given, ROOT / "target/release/sim_stub", shutil.which("sim_stub")):
        if candidate and Path(candidate).is_file():
            return str(candidate)
    raise WorldError("sim_stub not found (build it: cargo build --release -p sim_stub, or pass --sim-stub)")


def load_world(name, sim_stub):
    """The world file of any pernav world (a shipped name, a file, gen:<family>:<seed>),
    written out by `sim_stub --dump-world`, so it is read as sim_stub reads it."""
    done = subprocess.run([sim_stub, "--world", name, "--dump-world"], capture_output=True, text=True)
    if done.returncode != 0:
        raise WorldError(f"world {name!r}: {done.stderr.strip().splitlines()[-1] if done.stderr.strip() else 'refused'}")
    return yaml.safe_load(done.stdout)


class Trials:
    """sim_stub's seeded trials (start, goal, mover phases), asked of sim_stub once per seed."""

    def __init__(self, world, sim_stub):
        self.world, self.sim_stub, self.cache = world, sim_stub, {}

    def __call__(self, seed):
        if seed not in self.cache:
            done = subprocess.run([self.sim_stub, "--world", self.world, "--episode", str(seed)],
                                  capture_output=True, text=True)
            if done.returncode != 0:
                raise WorldError(done.stderr.strip())
            self.cache[seed] = yaml.safe_load(done.stdout)[0]
        return self.cache[seed]


def segments(world):
    for wall in world.get("walls") or []:
        if "segment" in wall:
            yield wall["segment"]
        else:
            points = wall["polyline"]
            yield from zip(points, points[1:])


def mjcf(world):
    """The world and the robot as an MJCF model. Robot geoms are in group 3, the world's in
    0 and movers' in 1, so the lidar sees the world and movers but never the robot."""
    geoms = []
    for k, (a, b) in enumerate(segments(world)):
        (ax, ay), (bx, by) = a, b
        length = math.hypot(bx - ax, by - ay)
        if length < 1e-9:
            continue
        yaw = math.atan2(by - ay, bx - ax)
        geoms.append(f'<geom name="wall{k}" type="box" size="{length / 2 + WALL_THICKNESS / 2} {WALL_THICKNESS / 2} '
                     f'{WALL_HEIGHT / 2}" pos="{(ax + bx) / 2} {(ay + by) / 2} {WALL_HEIGHT / 2}" '
                     f'euler="0 0 {yaw}" group="0" rgba=".6 .6 .6 1"/>')
    meshes = []
    for k, obstacle in enumerate(world.get("obstacles") or []):
        if "box" in obstacle:
            o = obstacle["box"]
            (cx, cy), (w, h) = o["center"], o["size"]
            geoms.append(f'<geom name="obstacle{k}" type="box" size="{w / 2} {h / 2} {WALL_HEIGHT / 2}" '
                         f'pos="{cx} {cy} {WALL_HEIGHT / 2}" euler="0 0 {o.get("yaw", 0.0)}" group="0"/>')
        elif "circle" in obstacle:
            o = obstacle["circle"]
            cx, cy = o["center"]
            geoms.append(f'<geom name="obstacle{k}" type="cylinder" size="{o["radius"]} {WALL_HEIGHT / 2}" '
                         f'pos="{cx} {cy} {WALL_HEIGHT / 2}" group="0"/>')
        else:
            points = obstacle["polygon"]["points"]
            vertices = " ".join(f"{x} {y} {z}" for x, y in points for z in (0.0, WALL_HEIGHT))
            meshes.append(f'<mesh name="polygon{k}" vertex="{vertices}"/>')
            geoms.append(f'<geom name="obstacle{k}" type="mesh" mesh="polygon{k}" group="0"/>')
    movers = []
    for k, mover in enumerate(world.get("movers") or []):
        if "agent" in mover and not mover.get("circle"):
            raise WorldError(f"movers[{k}]: an agent must be a circle")
        x, y = mover["path"][0] if mover.get("path") else (mover.get("agent") or {}).get("start") or (0.0, 0.0)
        if mover.get("circle"):
            shape = f'type="cylinder" size="{mover["circle"]["radius"]} {WALL_HEIGHT / 2}"'
        else:
            w, h = mover["box"]["size"]
            shape = f'type="box" size="{w / 2} {h / 2} {WALL_HEIGHT / 2}"'
        movers.append(f'<body name="mover{k}" mocap="true" pos="{x} {y} {WALL_HEIGHT / 2}">'
                      f'<geom name="mover{k}" {shape} group="1" rgba="1 .5 0 1"/></body>')
    radius = (world.get("robot") or {}).get("radius", 0.105)

    def wheel(side, y):
        # A sphere: it touches the floor at one point, as a narrow rubber tyre does (a
        # cylinder's several contact points across its width scrub in every turn).
        return (f'<body name="wheel_{side}" pos="0 {y} {WHEEL_RADIUS}">'
                f'<joint name="wheel_{side}" type="hinge" axis="0 1 0" armature="{ROTOR_INERTIA}"/>'
                f'<geom name="wheel_{side}" type="sphere" size="{WHEEL_RADIUS}" mass="{WHEEL_MASS}" group="3" '
                f'solref="0.004 1" solimp="0.99 0.999 0.0005"/></body>')

    return f"""
<mujoco model="pernav_physics">
  <compiler angle="radian"/>
  <!-- impratio: friction as stiff as the normal force (the default lets a wheel creep). -->
  <option timestep="{PHYSICS_DT}" integrator="implicitfast" impratio="10" cone="elliptic"/>
  <asset>{''.join(meshes)}</asset>
  <default><geom friction="{WHEEL_FRICTION} 0.005 0.0001" contype="1" conaffinity="1"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" group="2"/>
    {''.join(geoms)}
    {''.join(movers)}
    <body name="base_footprint" pos="0 0 0">
      <freejoint name="base"/>
      <geom name="chassis" type="cylinder" size="{radius} 0.085" pos="0 0 0.105" mass="{BODY_MASS - BALLAST_MASS}" group="3"/>
      <geom name="ballast" type="box" size="0.05 0.06 0.03" pos="{BALLAST_X} 0 0.05" mass="{BALLAST_MASS}" contype="0" conaffinity="0" group="4"/>
      <geom name="caster" type="sphere" size="0.01" pos="{CASTER_X} 0 0.01" condim="1" priority="1" mass="0.01" group="3"/>
      <site name="lidar" pos="{LIDAR_MOUNT[0]} {LIDAR_MOUNT[1]} {LIDAR_MOUNT[2]}"/>
      {wheel("left", WHEEL_SEPARATION / 2)}
      {wheel("right", -WHEEL_SEPARATION / 2)}
    </body>
  </worldbody>
  <actuator>
    <motor name="wheel_left" joint="wheel_left" ctrllimited="true" ctrlrange="-{MOTOR_TORQUE} {MOTOR_TORQUE}"/>
    <motor name="wheel_right" joint="wheel_right" ctrllimited="true" ctrlrange="-{MOTOR_TORQUE} {MOTOR_TORQUE}"/>
  </actuator>
</mujoco>"""


def occupancy_grid(world):
    """The world as map_server would serve it from a map of its walls and obstacles: 100 where
    something is, 0 elsewhere, 0.05 m cells over the world's bounds, in the map frame (which
    is the world's). Rasterised here, not by sim_stub."""
    (x0, y0), (x1, y1) = world["bounds"]["min"], world["bounds"]["max"]
    width = int(math.ceil((x1 - x0) / MAP_RESOLUTION))
    height = int(math.ceil((y1 - y0) / MAP_RESOLUTION))
    xs = x0 + (np.arange(width) + 0.5) * MAP_RESOLUTION
    ys = y0 + (np.arange(height) + 0.5) * MAP_RESOLUTION
    X, Y = np.meshgrid(xs, ys)
    hit = np.zeros_like(X, dtype=bool)
    half = MAP_RESOLUTION / 2
    for (ax, ay), (bx, by) in segments(world):
        dx, dy = bx - ax, by - ay
        t = np.clip(((X - ax) * dx + (Y - ay) * dy) / max(dx * dx + dy * dy, 1e-12), 0.0, 1.0)
        hit |= np.hypot(X - (ax + t * dx), Y - (ay + t * dy)) <= half
    for obstacle in world.get("obstacles") or []:
        if "box" in obstacle:
            o = obstacle["box"]
            (cx, cy), (w, h), yaw = o["center"], o["size"], o.get("yaw", 0.0)
            c, s = math.cos(yaw), math.sin(yaw)
            u, v = c * (X - cx) + s * (Y - cy), -s * (X - cx) + c * (Y - cy)
            hit |= (np.abs(u) <= w / 2 + half) & (np.abs(v) <= h / 2 + half)
        elif "circle" in obstacle:
            o = obstacle["circle"]
            hit |= np.hypot(X - o["center"][0], Y - o["center"][1]) <= o["radius"] + half
        else:
            points = obstacle["polygon"]["points"]
            inside = np.ones_like(hit)
            area = sum(ax * by - bx * ay for (ax, ay), (bx, by) in zip(points, points[1:] + points[:1]))
            sign = 1.0 if area > 0 else -1.0
            for (ax, ay), (bx, by) in zip(points, points[1:] + points[:1]):
                edge = math.hypot(bx - ax, by - ay) or 1.0
                inside &= sign * ((bx - ax) * (Y - ay) - (by - ay) * (X - ax)) / edge >= -half
            hit |= inside
    grid = OccupancyGrid()
    grid.header.frame_id = "map"
    grid.info.resolution = MAP_RESOLUTION
    grid.info.width, grid.info.height = width, height
    grid.info.origin.position.x, grid.info.origin.position.y = x0, y0
    grid.info.origin.orientation.w = 1.0
    grid.data = np.where(hit, 100, 0).astype(np.int8).ravel().tolist()
    return grid


def quaternion(yaw):
    return math.sin(yaw / 2), math.cos(yaw / 2)


def transform(parent, child, x, y, yaw, stamp, z=0.0):
    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = parent, child
    t.header.stamp = stamp
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = x, y, z
    t.transform.rotation.z, t.transform.rotation.w = quaternion(yaw)
    return t


@dataclass
class Mover:
    """A kinematic body walking its path back and forth (sim_stub's phase, no jitter). One
    that yields turns back where its next step would touch the robot, as sim_stub's movers
    do; one that does not walks on and pushes the robot aside."""
    path: list
    speed: float
    radius: float = None  # a circle's, else `half` is a box's half size (axis-aligned)
    half: tuple = None
    s: float = 0.0
    direction: float = 1.0
    lengths: list = field(default_factory=list)

    def __post_init__(self):
        self.lengths = [0.0]
        for (ax, ay), (bx, by) in zip(self.path, self.path[1:]):
            self.lengths.append(self.lengths[-1] + math.hypot(bx - ax, by - ay))

    @classmethod
    def of(cls, spec):
        if spec.get("circle"):
            return cls(spec["path"], spec["speed"], radius=spec["circle"]["radius"])
        w, h = spec["box"]["size"]
        return cls(spec["path"], spec["speed"], half=(w / 2, h / 2))

    def gap_to_disc(self, at, centre, radius):
        dx, dy = centre[0] - at[0], centre[1] - at[1]
        if self.radius is not None:
            return math.hypot(dx, dy) - self.radius - radius
        ox, oy = max(abs(dx) - self.half[0], 0.0), max(abs(dy) - self.half[1], 0.0)
        return math.hypot(ox, oy) - radius

    def step(self, dt, robot=None):
        """`robot`: (centre, radius) to yield to, or None to walk on regardless."""
        total = self.lengths[-1]
        s, direction = self.s + self.direction * self.speed * dt, self.direction
        if s > total:
            s, direction = max(2 * total - s, 0.0), -1.0
        elif s < 0:
            s, direction = min(-s, total), 1.0
        if robot is not None and self.gap_to_disc(self.position(s), *robot) < MOVER_GAP:
            self.direction = -self.direction
            return
        self.s, self.direction = s, direction

    def position(self, s=None):
        s = self.s if s is None else s
        for i in range(len(self.path) - 1):
            if s <= self.lengths[i + 1] or i == len(self.path) - 2:
                span = self.lengths[i + 1] - self.lengths[i]
                t = 0.0 if span <= 0 else min(max((s - self.lengths[i]) / span, 0.0), 1.0)
                (ax, ay), (bx, by) = self.path[i], self.path[i + 1]
                return ax + t * (bx - ax), ay + t * (by - ay)
        return tuple(self.path[0])


# Agents (movers with goals of their own) steer by sampling velocities, as a person picks a
# heading that stays clear (a velocity-sampling avoider; sim_stub's agents steer by the social
# force model instead): every AGENT_DECISION seconds each takes, of the headings within ±90°
# of its goal's and two speeds, the one nearest its goal's at full speed that keeps AGENT_GAP
# from the walls, the other agents and (when it sees it) the robot over AGENT_LOOKAHEAD at
# their current velocities; if none does, it stands.
AGENT_DECISION = 0.1  # s
AGENT_LOOKAHEAD = 1.0  # s
AGENT_GAP = 0.05  # m, surface to surface
AGENT_HEADINGS = [0.0, 20.0, -20.0, 40.0, -40.0, 60.0, -60.0, 90.0, -90.0]  # degrees off the goal's
AGENT_ARRIVAL = 0.3  # m: a new goal
AGENT_PATIENCE = 8.0  # s without getting 0.1 m closer: a new goal
AGENT_GOAL_DISTANCE = 1.0  # m: a new goal is at least this far


@dataclass
class Agent:
    """A disc walking to goals of its own, drawn from the free cells of the simulator's own
    rasterised map with its own random stream (not sim_stub's)."""
    radius: float
    speed: float
    sees_robot: bool = True
    region: tuple = None  # (x0, y0, x1, y1) its goals are drawn in; None: the world's bounds
    start: tuple = None
    x: float = 0.0
    y: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    goal: tuple = (0.0, 0.0)
    best: float = math.inf
    since: float = 0.0
    clock: float = 0.0

    @classmethod
    def of(cls, spec):
        a = spec.get("agent") or {}
        region = a.get("region")
        return cls(spec["circle"]["radius"], spec["speed"], a.get("sees_robot", True),
                   (*region["min"], *region["max"]) if region else None,
                   tuple(a["start"]) if a.get("start") else None)

    def position(self):
        return self.x, self.y


class FreeSpace:
    """Where a disc of a given radius fits: the rasterised map's free cells, the occupied ones
    grown by the radius."""

    def __init__(self, world, radius):
        grid = occupancy_grid(world)
        info = grid.info
        occupied = np.array(grid.data, dtype=np.int16).reshape(info.height, info.width) > 50
        cells = int(math.ceil(radius / MAP_RESOLUTION))
        padded = np.pad(occupied, cells, constant_values=True)  # out of bounds is not free
        h, w = occupied.shape
        grown = occupied.copy()
        for dy in range(-cells, cells + 1):
            for dx in range(-cells, cells + 1):
                if math.hypot(dx, dy) * MAP_RESOLUTION <= radius:
                    grown |= padded[cells + dy:cells + dy + h, cells + dx:cells + dx + w]
        self.blocked = grown
        self.origin = (info.origin.position.x, info.origin.position.y)
        self.shape = occupied.shape

    def free(self, x, y):
        i = int((y - self.origin[1]) // MAP_RESOLUTION)
        j = int((x - self.origin[0]) // MAP_RESOLUTION)
        return 0 <= i < self.shape[0] and 0 <= j < self.shape[1] and not self.blocked[i, j]

    def draw(self, rng, region=None, away_from=None, distance=0.0, tries=500):
        """A free point (in `region`, at least `distance` from `away_from`), or None."""
        (x0, y0) = self.origin
        x1, y1 = x0 + self.shape[1] * MAP_RESOLUTION, y0 + self.shape[0] * MAP_RESOLUTION
        if region:
            x0, y0, x1, y1 = max(x0, region[0]), max(y0, region[1]), min(x1, region[2]), min(y1, region[3])
        for _ in range(tries):
            x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
            if self.free(x, y) and (away_from is None or math.dist((x, y), away_from) >= distance):
                return x, y
        return None


def steer(agent, others, robot, space, rng):
    """The agent's velocity for the next AGENT_DECISION seconds (see AGENT_HEADINGS); a new goal
    on arrival or when it has made no progress for AGENT_PATIENCE."""
    to_goal = math.dist(agent.position(), agent.goal)
    if to_goal < agent.best - 0.1:
        agent.best, agent.since = to_goal, agent.clock
    if to_goal < AGENT_ARRIVAL or agent.clock - agent.since > AGENT_PATIENCE:
        goal = space.draw(rng, agent.region, agent.position(), AGENT_GOAL_DISTANCE) or agent.goal
        agent.goal, agent.best, agent.since = goal, math.dist(agent.position(), goal), agent.clock
    bearing = math.atan2(agent.goal[1] - agent.y, agent.goal[0] - agent.x)
    discs = [(o.x, o.y, o.vx, o.vy, o.radius) for o in others]
    if agent.sees_robot and robot is not None:
        discs.append(robot)
    for speed in (agent.speed, agent.speed / 2):
        for offset in AGENT_HEADINGS:
            a = bearing + math.radians(offset)
            vx, vy = speed * math.cos(a), speed * math.sin(a)
            clear = True
            # Where it is at the next decision, then over the lookahead.
            for t in (AGENT_DECISION, *(AGENT_LOOKAHEAD * k / 4 for k in range(1, 5))):
                px, py = agent.x + vx * t, agent.y + vy * t
                if not space.free(px, py) or any(
                        math.hypot(px - (ox + ovx * t), py - (oy + ovy * t)) < agent.radius + r + AGENT_GAP
                        for ox, oy, ovx, ovy, r in discs):
                    clear = False
                    break
            if clear:
                return vx, vy
    return 0.0, 0.0


class PhysicsSim:
    """The simulation: MuJoCo's model and data, the robot's odometry, episodes and truth."""

    def __init__(self, world, seed=0, max_wheel_speed=0.22, noise=True, movers_yield=True):
        self.world = world
        self.model = mujoco.MjModel.from_xml_string(mjcf(world))
        self.data = mujoco.MjData(self.model)
        self.rng = np.random.default_rng(seed)
        self.noise = noise
        self.max_wheel = max_wheel_speed / WHEEL_RADIUS  # rad/s
        m = self.model
        self.base = m.body("base_footprint").id
        self.free_qpos = m.joint("base").qposadr[0]
        self.free_qvel = m.joint("base").dofadr[0]
        self.wheels = [m.joint("wheel_left").qposadr[0], m.joint("wheel_right").qposadr[0]]
        self.wheel_dofs = [m.joint("wheel_left").dofadr[0], m.joint("wheel_right").dofadr[0]]
        self.robot_geoms = {m.geom(n).id for n in ("chassis", "caster", "wheel_left", "wheel_right")}
        self.body_geoms = {m.geom(n).id for n in ("chassis",)}
        self.floor = m.geom("floor").id
        self.lidar_site = m.site("lidar").id
        angles = np.arange(BEAMS) * (2 * math.pi / BEAMS)
        self.beam_angles = angles
        self.geomgroup = np.array([1, 1, 0, 0, 0, 0], dtype=np.uint8)  # world and movers only
        self.movers = [Agent.of(mv) if "agent" in mv else Mover.of(mv) for mv in world.get("movers") or []]
        self.agent_space = {}
        for mover in self.movers:
            if isinstance(mover, Agent) and mover.radius not in self.agent_space:
                self.agent_space[mover.radius] = FreeSpace(world, mover.radius + AGENT_GAP)
        self.agent_clock = 0.0
        self.movers_yield = movers_yield
        self.robot_radius = (world.get("robot") or {}).get("radius", 0.105)
        self.mover_bodies = [m.body(f"mover{k}").mocapid[0] for k in range(len(self.movers))]
        self.command = (0.0, 0.0)
        self.episode = 0
        self.goal = (0.0, 0.0)
        self.start = (0.0, 0.0, 0.0)
        self.place((0.0, 0.0, 0.0))

    # --- time and truth
    def time_ns(self):
        return int(round(self.data.time * 1e9))

    def true_pose(self):
        q = self.data.qpos[self.free_qpos:self.free_qpos + 7]
        w, x, y, z = q[3:7]
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        return float(q[0]), float(q[1]), yaw

    # --- episodes
    def place(self, start, goal=None, phases=None, reset_time=False):
        """The robot at `start` (x, y, yaw), at rest, odometry starting there; movers at their
        phases. The report of the episode that ends here is returned."""
        report = self.report() if self.episode > 0 else None
        d = self.data
        if reset_time:
            mujoco.mj_resetData(self.model, d)
        x, y, yaw = start
        d.qpos[self.free_qpos:self.free_qpos + 3] = (x, y, 0.0005)
        s, c = quaternion(yaw)
        d.qpos[self.free_qpos + 3:self.free_qpos + 7] = (c, 0.0, 0.0, s)
        d.qvel[:] = 0.0
        for j in self.wheels:
            d.qpos[j] = 0.0
        d.ctrl[:] = 0.0
        self.command = (0.0, 0.0)
        self.wheel_target = [0.0, 0.0]
        self.wheel_integral = [0.0, 0.0]
        for k, mover in enumerate(self.movers):
            phase = phases[k] if phases and k < len(phases) else None
            if isinstance(mover, Agent):
                self.start_agent(mover, phase, (x, y))
            elif phase:
                mover.s, mover.direction = phase["s"], phase["direction"]
            else:
                mover.s, mover.direction = 0.0, 1.0
            mx, my = mover.position()
            d.mocap_pos[self.mover_bodies[k]] = (mx, my, WALL_HEIGHT / 2)
        mujoco.mj_forward(self.model, d)
        self.odom = [x, y, yaw]
        self.last_wheels = [0.0, 0.0]
        self.start = tuple(start)
        if goal is not None:
            self.goal = tuple(goal)
        self.episode += 1
        self.contacts = 0
        self.in_contact = False
        self.path = 0.0
        self.last_xy = (x, y)
        self.started_ns = self.time_ns()
        return report

    def start_agent(self, agent, phase, robot):
        """An agent at the trial's start for it (sim_stub's trials give one), else at its
        world's `start`, else a free point 0.8 m or more from the robot; a first goal of its own."""
        space = self.agent_space[agent.radius]
        at = (phase or {}).get("at") or agent.start or space.draw(self.rng, agent.region, robot, 0.8)
        if at is None:
            raise WorldError("an agent has no free point to start from")
        agent.x, agent.y = at
        agent.vx = agent.vy = 0.0
        agent.goal = space.draw(self.rng, agent.region, at, AGENT_GOAL_DISTANCE) or tuple(at)
        agent.best, agent.since, agent.clock = math.dist(at, agent.goal), 0.0, 0.0

    def step_agents(self, dt):
        """Each agent walks on at the velocity it chose; every AGENT_DECISION it chooses again."""
        agents = [m for m in self.movers if isinstance(m, Agent)]
        if not agents:
            return
        self.agent_clock += dt
        if self.agent_clock >= AGENT_DECISION:
            self.agent_clock = 0.0
            (rx, ry), (v, w) = self.last_xy, self.wheel_twist()
            _, _, yaw = self.true_pose()
            robot = (rx, ry, v * math.cos(yaw), v * math.sin(yaw), self.robot_radius)
            for agent in agents:
                others = [o for o in agents if o is not agent]
                agent.vx, agent.vy = steer(agent, others, robot, self.agent_space[agent.radius], self.rng)
        for agent in agents:
            agent.clock += dt
            agent.x += agent.vx * dt
            agent.y += agent.vy * dt

    def report(self):
        x, y, _ = self.true_pose()
        return {"episode": self.episode, "contacts": self.contacts,
                "goal_distance": math.hypot(x - self.goal[0], y - self.goal[1]),
                "path_length": self.path, "duration": (self.time_ns() - self.started_ns) * 1e-9,
                "start": list(self.start), "goal": list(self.goal), "end": [x, y]}

    # --- driving
    def set_command(self, linear, angular):
        """cmd_vel as the TurtleBot3's firmware takes it: non-finite stops the robot, the
        body limits clamp, and each wheel is clipped to its top speed on its own."""
        if not (math.isfinite(linear) and math.isfinite(angular)):
            self.command = (0.0, 0.0)
            self.wheel_target = [0.0, 0.0]
            return False
        v = min(max(linear, -MAX_LINEAR), MAX_LINEAR)
        w = min(max(angular, -MAX_ANGULAR), MAX_ANGULAR)
        self.command = (v, w)
        left = (v - w * WHEEL_SEPARATION / 2) / WHEEL_RADIUS
        right = (v + w * WHEEL_SEPARATION / 2) / WHEEL_RADIUS
        clip = lambda u: min(max(u, -self.max_wheel), self.max_wheel)  # noqa: E731
        self.wheel_target = [clip(left), clip(right)]
        return True

    def drive_motors(self):
        """One step of each wheel's PI speed loop, its torque clipped (and the integral held
        while clipped, so it does not wind up)."""
        d = self.data
        for k, dof in enumerate(self.wheel_dofs):
            error = self.wheel_target[k] - float(d.qvel[dof])
            integral = self.wheel_integral[k] + error * PHYSICS_DT
            torque = MOTOR_GAIN * error + MOTOR_INTEGRAL * integral
            if abs(torque) <= MOTOR_TORQUE:
                self.wheel_integral[k] = integral
            d.ctrl[k] = min(max(torque, -MOTOR_TORQUE), MOTOR_TORQUE)

    def step(self, n=1):
        m, d = self.model, self.data
        for _ in range(n):
            # Where this step starts: the last step's end.
            robot = (self.last_xy, self.robot_radius) if self.movers_yield else None
            self.step_agents(PHYSICS_DT)
            for k, mover in enumerate(self.movers):
                if not isinstance(mover, Agent):
                    mover.step(PHYSICS_DT, robot)
                mx, my = mover.position()
                d.mocap_pos[self.mover_bodies[k]] = (mx, my, WALL_HEIGHT / 2)
            self.drive_motors()
            mujoco.mj_step(m, d)
            self.integrate_odometry()
            touching = self.touching()
            if touching and not self.in_contact:
                self.contacts += 1
            self.in_contact = touching
            x, y, _ = self.true_pose()
            self.path += math.hypot(x - self.last_xy[0], y - self.last_xy[1])
            self.last_xy = (x, y)

    def touching(self):
        d = self.data
        for i in range(d.ncon):
            c = d.contact[i]
            pair = {c.geom1, c.geom2}
            if pair & self.robot_geoms and self.floor not in pair and not pair <= self.robot_geoms:
                return True
        return False

    def integrate_odometry(self):
        """Dead reckoning from the wheel joints, as the TurtleBot3's node does from encoders."""
        d = self.data
        now = [float(d.qpos[j]) for j in self.wheels]
        dl, dr = ((now[i] - self.last_wheels[i]) * WHEEL_RADIUS for i in range(2))
        self.last_wheels = now
        ds, dyaw = (dl + dr) / 2, (dr - dl) / WHEEL_SEPARATION
        mid = self.odom[2] + dyaw / 2
        self.odom[0] += ds * math.cos(mid)
        self.odom[1] += ds * math.sin(mid)
        self.odom[2] = math.remainder(self.odom[2] + dyaw, 2 * math.pi)

    def wheel_twist(self):
        wl, wr = (float(self.data.qvel[j]) * WHEEL_RADIUS for j in self.wheel_dofs)
        return (wl + wr) / 2, (wr - wl) / WHEEL_SEPARATION

    def scan(self):
        """The LDS-01 at its mount: REP 117 ranges (+inf nothing in range, -inf too close)."""
        m, d = self.model, self.data
        origin = d.site_xpos[self.lidar_site].copy()
        _, _, yaw = self.true_pose()
        a = yaw + self.beam_angles
        vec = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1).ravel()
        dist = np.full(BEAMS, -1.0)
        geomid = np.full(BEAMS, -1, dtype=np.int32)
        mujoco.mj_multiRay(m, d, origin, vec, self.geomgroup, 1, self.base, geomid, dist, None, BEAMS, RANGE_MAX + 1.0)
        ranges = dist.copy()
        hit = dist >= 0
        if self.noise:
            sigma = np.where(ranges < 0.5, 0.015, 0.05 * ranges)
            ranges = ranges + sigma * self.rng.standard_normal(BEAMS)
        out = np.where(~hit | (ranges > RANGE_MAX), math.inf, np.where(ranges < RANGE_MIN, -math.inf, ranges))
        return out.astype(np.float32)


class Node:
    """The ROS 2 side: topics, services and the stepping of either mode."""

    def __init__(self, context, sim, args):
        self.sim, self.args = sim, args
        self.lock = threading.RLock()
        self.node = rclpy.create_node("physics_sim", context=context)
        n = self.node
        self.pub_scan = n.create_publisher(LaserScan, "/scan", RELIABLE)
        self.pub_odom = n.create_publisher(Odometry, "/odom", RELIABLE)
        self.pub_tf = n.create_publisher(TFMessage, "/tf", QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.pub_tf_static = n.create_publisher(TFMessage, "/tf_static", LATCHED)
        self.pub_clock = n.create_publisher(Clock, "/clock", CLOCK_QOS)
        self.pub_map = n.create_publisher(OccupancyGrid, "/map", LATCHED)
        self.pub_goal = n.create_publisher(PoseStamped, "/goal_pose", LATCHED)
        self.pub_truth = n.create_publisher(Odometry, "~/truth", RELIABLE)
        # Every mover's true position with each scan (map frame, the scan's stamp): what a
        # test compares a tracker with, as Gazebo's model states are.
        self.pub_movers = n.create_publisher(PoseArray, "~/movers", RELIABLE) if sim.movers else None
        n.create_subscription(Twist, "/cmd_vel", self.on_cmd, 10)
        n.create_subscription(UInt32, "~/step_physics", self.on_step_physics, 10)
        n.create_service(Empty, "/reset_world", self.on_reset_world)
        n.create_service(Empty, "/reset_simulation", self.on_reset_simulation)
        n.create_service(Empty, "/pause_physics", lambda q, r: self.set_paused(True, r))
        n.create_service(Empty, "/unpause_physics", lambda q, r: self.set_paused(False, r))
        if ResetEpisode is not None:
            n.create_service(ResetEpisode, "~/reset_episode", self.on_reset_episode)
        self.trials = Trials(args.world, args.sim_stub_path)
        self.paused = args.mode == "stepped"
        self.bad_commands = 0
        self.next_due = {"scan": 0, "odom": 0, "clock": 0}
        # Published once, stamped at load, as map_server does; the static frames likewise.
        stamp = self.stamp()
        grid = occupancy_grid(sim.world)
        grid.header.stamp = stamp
        self.pub_map.publish(grid)
        statics = [transform("base_footprint", "base_scan", LIDAR_MOUNT[0], LIDAR_MOUNT[1], 0.0, stamp, LIDAR_MOUNT[2]),
                   transform("base_footprint", "base_link", 0.0, 0.0, 0.0, stamp, 0.010)]
        if args.localiser == "none":
            statics.append(transform("map", "odom", 0.0, 0.0, 0.0, stamp))
        self.pub_tf_static.publish(TFMessage(transforms=statics))
        self.publish_goal()
        self.publish_all()
        if args.mode == "realtime":
            self.node.create_timer(0.01 / args.rtf, self.tick)

    # --- messages
    def stamp(self):
        ns = self.sim.time_ns()
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def publish_clock(self):
        self.pub_clock.publish(Clock(clock=self.stamp()))

    def publish_odom(self):
        sim, stamp = self.sim, self.stamp()
        x, y, yaw = sim.odom
        o = Odometry()
        o.header.stamp, o.header.frame_id, o.child_frame_id = stamp, "odom", "base_footprint"
        o.pose.pose.position.x, o.pose.pose.position.y = x, y
        o.pose.pose.orientation.z, o.pose.pose.orientation.w = quaternion(yaw)
        o.twist.twist.linear.x, o.twist.twist.angular.z = sim.wheel_twist()
        self.pub_odom.publish(o)
        transforms = [transform("odom", "base_footprint", x, y, yaw, stamp)]
        tx, ty, tyaw = sim.true_pose()
        if self.args.localiser == "truth":
            # map -> odom that puts the odometry's pose on the true one: map_from_odom =
            # map_from_base * (odom_from_base)^-1, as AMCL publishes its correction.
            dyaw = tyaw - yaw
            c, s = math.cos(dyaw), math.sin(dyaw)
            transforms.append(transform("map", "odom", tx - (c * x - s * y), ty - (s * x + c * y), dyaw, stamp))
        self.pub_tf.publish(TFMessage(transforms=transforms))
        truth = Odometry()
        truth.header.stamp, truth.header.frame_id, truth.child_frame_id = stamp, "map", "base_footprint"
        truth.pose.pose.position.x, truth.pose.pose.position.y = tx, ty
        truth.pose.pose.orientation.z, truth.pose.pose.orientation.w = quaternion(tyaw)
        self.pub_truth.publish(truth)

    def publish_scan(self):
        s = LaserScan()
        s.header.stamp, s.header.frame_id = self.stamp(), "base_scan"
        s.angle_min, s.angle_increment = 0.0, 2 * math.pi / BEAMS
        s.angle_max = s.angle_increment * (BEAMS - 1)
        s.scan_time = 1.0 / SCAN_RATE
        s.range_min, s.range_max = RANGE_MIN, RANGE_MAX
        s.ranges = self.sim.scan().tolist()
        self.pub_scan.publish(s)
        if self.pub_movers is not None:
            movers = PoseArray()
            movers.header.stamp, movers.header.frame_id = s.header.stamp, "map"
            for mover in self.sim.movers:
                pose = Pose()
                pose.position.x, pose.position.y = (float(v) for v in mover.position())
                pose.orientation.w = 1.0
                movers.poses.append(pose)
            self.pub_movers.publish(movers)

    def publish_all(self):
        """Odometry before the scan of the same stamp (a lockstep client waits on the scan)."""
        self.publish_odom()
        self.publish_scan()
        self.publish_clock()
        t = self.sim.time_ns()
        self.next_due = {"odom": t + int(1e9 / ODOM_RATE), "scan": t + int(1e9 / SCAN_RATE),
                         "clock": t + int(1e9 / CLOCK_RATE)}

    def publish_goal(self):
        g = PoseStamped()
        g.header.stamp, g.header.frame_id = self.stamp(), "odom"
        g.pose.position.x, g.pose.position.y = self.sim.goal
        g.pose.orientation.w = 1.0
        self.pub_goal.publish(g)

    # --- stepping
    def tick(self):
        """Realtime: 10 ms of sim time per timer tick (the timer runs --rtf times faster)."""
        with self.lock:
            if self.paused:
                return
            self.advance(int(round(0.01 / PHYSICS_DT)))

    def advance(self, steps):
        sim = self.sim
        for _ in range(steps):
            sim.step()
            t = sim.time_ns()
            if t >= self.next_due["odom"]:
                self.publish_odom()
                self.next_due["odom"] += int(1e9 / ODOM_RATE)
            if t >= self.next_due["scan"]:
                self.publish_scan()
                self.next_due["scan"] += int(1e9 / SCAN_RATE)
            if t >= self.next_due["clock"]:
                self.publish_clock()
                self.next_due["clock"] += int(1e9 / CLOCK_RATE)

    def on_cmd(self, msg):
        with self.lock:
            if not self.sim.set_command(msg.linear.x, msg.angular.z):
                self.bad_commands += 1
                if self.bad_commands in (1, 10, 100) or self.bad_commands % 1000 == 0:
                    self.node.get_logger().warning(
                        f"cmd_vel: non-finite command ({msg.linear.x}, {msg.angular.z}): robot stopped "
                        f"({self.bad_commands} so far)")
            if self.args.mode == "stepped" and self.paused:
                # One control period of sim time, then the state of that instant.
                self.sim.step(int(round(self.args.control_period / PHYSICS_DT)))
                self.publish_all()

    def on_step_physics(self, msg):
        with self.lock:
            if not self.paused:
                self.node.get_logger().warning("step_physics: ignored while running (pause first)")
                return
            self.advance(min(int(msg.data), 1_000_000))
            self.publish_all()

    def set_paused(self, paused, response):
        with self.lock:
            self.paused = paused
        return response

    # --- resets
    def episode_ended(self, report):
        if report is not None:
            print("truth " + json.dumps(report), flush=True)

    def on_reset_world(self, request, response):
        with self.lock:
            self.episode_ended(self.sim.place(self.sim.start))
            self.publish_goal()
            self.publish_all()
        return response

    def on_reset_simulation(self, request, response):
        with self.lock:
            self.episode_ended(self.sim.place(self.sim.start, reset_time=True))
            self.publish_goal()
            self.publish_all()
        return response

    def on_reset_episode(self, request, response):
        with self.lock:
            try:
                if request.random:
                    seed = request.seed if request.use_seed else int(self.sim.rng.integers(0, 2**63))
                    trial = self.trials(seed)
                    start, goal, phases = trial["start"], trial["goal"], trial.get("movers")
                else:
                    q = request.start.orientation
                    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
                    values = [request.start.position.x, request.start.position.y, request.goal.x, request.goal.y]
                    if not (all(math.isfinite(v) for v in values) and abs(norm - 1.0) < 1e-3):
                        raise WorldError("start and goal must be finite and start.orientation a unit quaternion")
                    yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
                    start, goal, phases = (values[0], values[1], yaw), values[2:], None
            except WorldError as e:
                response.success, response.message = False, str(e)
                response.episode = self.sim.episode
                return response
            self.episode_ended(self.sim.place(start, goal, phases))
            self.publish_goal()
            self.publish_all()
            response.success, response.episode = True, self.sim.episode
            response.start.position.x, response.start.position.y = float(start[0]), float(start[1])
            response.start.orientation.z, response.start.orientation.w = quaternion(float(start[2]))
            response.goal.x, response.goal.y = float(goal[0]), float(goal[1])
            response.new_map = False
        return response


def main(argv=None):
    ap = argparse.ArgumentParser(prog="physics-sim", description=__doc__.split("\n\n")[0])
    ap.add_argument("--world", default="paper", help="a shipped name, a world file or gen:<family>:<seed>")
    ap.add_argument("--mode", choices=["realtime", "stepped"], default="realtime")
    ap.add_argument("--rtf", type=float, default=1.0, help="realtime: sim seconds per wall second")
    ap.add_argument("--control-period", type=float, default=0.25, help="stepped: sim seconds per /cmd_vel")
    ap.add_argument("--seed", type=int, default=0, help="lidar noise and unseeded episodes")
    ap.add_argument("--max-wheel-speed", type=float, default=0.22, help="each wheel's top rim speed, m/s")
    ap.add_argument("--localiser", choices=["truth", "none"], default="truth",
                    help="map -> odom: from the true pose on /tf (as AMCL would), or the identity on /tf_static")
    ap.add_argument("--no-noise", action="store_true", help="exact ranges (the LDS-01's noise off)")
    ap.add_argument("--movers", choices=["yield", "push"], default="yield",
                    help="yield: a mover turns back where it would touch the robot, as sim_stub's do; "
                         "push: it walks on and shoves the robot")
    ap.add_argument("--start", default=None, help="x,y,yaw of the first episode (default: sim_stub's seed 0)")
    ap.add_argument("--goal", default=None, help="x,y of the first episode's goal")
    ap.add_argument("--sim-stub", default=None, help="the sim_stub binary (reads worlds and trials)")
    ap.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    args = ap.parse_args(argv)
    for name, value, low, high in (("--rtf", args.rtf, 1e-3, 1000.0), ("--control-period", args.control_period, 1e-3, 60.0),
                                   ("--max-wheel-speed", args.max_wheel_speed, 1e-3, 10.0)):
        if not (math.isfinite(value) and low <= value <= high):
            ap.error(f"{name} must be in [{low}, {high}], got {value}")
    try:
        args.sim_stub_path = sim_stub_binary(args.sim_stub)
        world = load_world(args.world, args.sim_stub_path)
        sim = PhysicsSim(world, args.seed, args.max_wheel_speed, not args.no_noise, args.movers == "yield")
        if args.start:
            start = tuple(float(v) for v in args.start.split(","))
            goal = tuple(float(v) for v in (args.goal or "0,0").split(","))
        else:
            first = Trials(args.world, args.sim_stub_path)(args.seed)
            start, goal = first["start"], first["goal"]
        sim.episode = 0
        sim.place(start, goal)
    except (WorldError, ValueError) as e:
        print(f"physics-sim: {e}", file=sys.stderr)
        return 2
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=args.domain)

    def stop(*_):
        raise KeyboardInterrupt

    # SIGTERM (a launch file's, a test's) stops it as cleanly as SIGINT: the last truth line.
    signal.signal(signal.SIGTERM, stop)
    node = Node(context, sim, args)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node.node)
    print(f"physics_sim ready world={args.world} mode={args.mode} rtf={args.rtf}", flush=True)
    started = time.monotonic()
    try:
        # In short waits, so that a signal is seen even when nothing else wakes the
        # executor (the stepped mode has no timer).
        while rclpy.ok(context=context):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # SIGINT or SIGTERM (rclpy's handlers shut the context down): a clean stop
    finally:
        with node.lock:
            node.episode_ended(sim.report())
            wall = time.monotonic() - started
            print(f"physics_sim stopped: {sim.data.time:.2f} s of sim time in {wall:.2f} s "
                  f"({sim.data.time / max(wall, 1e-9):.1f}x real time)", flush=True)
        executor.shutdown()
        try:
            node.node.destroy_node()
        except Exception:  # the context may be gone already (SIGTERM)
            pass
        rclpy.try_shutdown(context=context)
    return 0


if __name__ == "__main__":
    sys.exit(main())
