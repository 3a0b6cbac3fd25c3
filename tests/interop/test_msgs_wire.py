"""Wire exactness of pernav_msgs against rosbags (ROS 2 Humble and Jazzy type stores).

For every message type, random values (and edge cases: NaN, ±inf, -0.0, empty and long
strings and sequences, fixed 36-double arrays, integer limits) are built from rosbags'
own field definitions, then:
  1. our encoding (`pernav_cdr encode`, the rustdds path ros2-client sends with) equals
     rosbags' `serialize_cdr` byte for byte;
  2. rosbags' `deserialize_cdr` reads our bytes back to the same values;
  3. our decoder reads rosbags' bytes, little and big endian, back to the same values.
"""

import math
import random
import re
import subprocess

import numpy as np
import pytest
import yaml
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.base import Nodetype

from conftest import ROOT, binary

SAMPLES_PER_TYPE = 40


class Yaml12Loader(yaml.CSafeLoader):
    """PyYAML speaks YAML 1.1, where `1e26` (no dot) is a string and `4_`, `1:20`, `yes` and
    `off` are numbers or booleans; serde_yaml_ng writes YAML 1.2 and leaves those unquoted.
    On libyaml's parser (the pure-Python one took three quarters of this file's time)."""


# YAML 1.1's int, float and bool resolvers out, and its `=` (the "value" key, which 1.2
# has not: serde_yaml_ng writes the string "=" bare), the 1.2 core schema's in.
Yaml12Loader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers
            if tag not in ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float", "tag:yaml.org,2002:bool",
                           "tag:yaml.org,2002:value")]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(true|True|TRUE|false|False|FALSE)$"), list("tTfF"))
Yaml12Loader.add_implicit_resolver("tag:yaml.org,2002:int", re.compile(r"^[-+]?[0-9]+$"), list("-+0123456789"))
Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$|^[-+]?\.(inf|Inf|INF)$|^\.(nan|NaN|NAN)$"),
    list("-+0123456789."),
)


def load_all(text):
    return list(yaml.load_all(text, Loader=Yaml12Loader))

INT_RANGES = {
    "int8": (-(2**7), 2**7 - 1), "uint8": (0, 2**8 - 1), "byte": (0, 2**8 - 1), "char": (0, 2**8 - 1),
    "int16": (-(2**15), 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1), "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1), "uint64": (0, 2**64 - 1),
}
FLOAT_EDGES = [0.0, -0.0, math.nan, math.inf, -math.inf, 1.0, -1.5]
STRINGS = ["", "odom", "base_scan", "héllo ✓ ロボット", "x" * 1000]


def our_types():
    out = subprocess.run([binary("pernav_cdr"), "types"], capture_output=True, text=True, check=True)
    return out.stdout.split()


def rosbags_name(ros_type: str) -> str:
    """rosbags has no `srv` or `action` kind: service halves and an action's goal, result and
    feedback are registered as messages of the same name."""
    return ros_type.replace("/srv/", "/msg/").replace("/action/", "/msg/")


def make_typestore(store):
    ts = get_typestore(store)
    srv = (ROOT / "msgs" / "srv" / "ResetEpisode.srv").read_text()
    request, response = srv.split("\n---\n")
    types = {}
    types.update(get_types_from_msg(request, "pernav_msgs/msg/ResetEpisode_Request"))
    types.update(get_types_from_msg(response, "pernav_msgs/msg/ResetEpisode_Response"))
    for name in ("TransitionBatch", "Weights"):
        text = (ROOT / "msgs" / "msg" / f"{name}.msg").read_text()
        types.update(get_types_from_msg(text, f"pernav_msgs/msg/{name}"))
    # What rosidl generates for an empty .srv half, and what rosbags has for std_msgs/Empty.
    empty = "uint8 structure_needs_at_least_one_member"
    types.update(get_types_from_msg(empty, "std_srvs/msg/Empty_Request"))
    types.update(get_types_from_msg(empty, "std_srvs/msg/Empty_Response"))
    # lifecycle_msgs' services, as their .srv files define them (rosbags has their
    # messages, State and Transition, but no services).
    for name, request, response in [
        ("ChangeState", "lifecycle_msgs/Transition transition", "bool success"),
        ("GetState", empty, "lifecycle_msgs/State current_state"),
        ("GetAvailableStates", empty, "lifecycle_msgs/State[] available_states"),
        ("GetAvailableTransitions", empty, "lifecycle_msgs/TransitionDescription[] available_transitions"),
    ]:
        types.update(get_types_from_msg(request, f"lifecycle_msgs/msg/{name}_Request"))
        types.update(get_types_from_msg(response, f"lifecycle_msgs/msg/{name}_Response"))
    # nav2_msgs as tests/rclpy/nav2_msgs defines it (rosbags has none of it): an action's
    # three parts, constants left out (rosbags reads them; they are not on the wire).
    nav2 = ROOT / "tests/rclpy/nav2_msgs"
    for action in ("NavigateToPose", "FollowPath"):
        parts = (nav2 / "action" / f"{action}.action").read_text().split("\n---\n")
        for part, text in zip(("Goal", "Result", "Feedback"), parts):
            types.update(get_types_from_msg(text, f"nav2_msgs/msg/{action}_{part}"))
    types.update(get_types_from_msg((nav2 / "msg/SpeedLimit.msg").read_text(), "nav2_msgs/msg/SpeedLimit"))
    ts.register(types)
    return ts


class Generator:
    """Random values for a rosbags type, as (plain python tree, rosbags object)."""

    def __init__(self, ts, rng: random.Random):
        self.ts, self.rng = ts, rng
        # How many sequences of messages enclose the field being drawn: inside one, sequences
        # stay short (a MarkerArray of 120 Markers, each with 120 points, colors and UV
        # coordinates and 1000-byte textures, costs Python minutes and tests nothing more).
        self.nesting = 0

    def base(self, kind: str):
        r = self.rng
        if kind == "bool":
            return r.random() < 0.5
        if kind in INT_RANGES:
            lo, hi = INT_RANGES[kind]
            return r.choice([lo, hi, 0, r.randint(lo, hi)])
        if kind in ("float32", "float64"):
            v = r.choice(FLOAT_EDGES) if r.random() < 0.3 else r.gauss(0.0, 10.0) * 10 ** r.randint(-30, 30)
            if kind == "float32":
                with np.errstate(over="ignore"):
                    v = float(np.float32(v))
            return v
        if kind == "string":
            return r.choice(STRINGS) if r.random() < 0.5 else "".join(
                chr(r.randint(0x20, 0x7E)) for _ in range(r.randint(1, 40)))
        raise NotImplementedError(kind)

    def field(self, node):
        nodetype, detail = node
        if nodetype == Nodetype.BASE:
            kind = detail[0]
            v = self.base(kind)
            return v, v
        if nodetype == Nodetype.NAME:
            return self.message(detail)
        if nodetype in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            inner, size = detail
            if nodetype == Nodetype.SEQUENCE:
                # Long sequences: up to 1000 values, up to 120 messages (a Path's poses, a
                # TFMessage's transforms: nested messages cost Python far more than bytes).
                long = self.rng.randint(300, 1000) if inner[0] == Nodetype.BASE else self.rng.randint(60, 120)
                size = self.rng.choice([0, 1, self.rng.randint(2, 30), long])
                if self.nesting:
                    size = min(size, 30 if inner[0] == Nodetype.BASE else 3)
            nested = nodetype == Nodetype.SEQUENCE and inner[0] != Nodetype.BASE
            self.nesting += nested
            pairs = [self.field(inner) for _ in range(size)]
            self.nesting -= nested
            plain = [p for p, _ in pairs]
            if inner[0] == Nodetype.BASE and inner[1][0] != "string":
                dtype = {"float32": np.float32, "float64": np.float64, "bool": np.bool_}.get(
                    inner[1][0], getattr(np, inner[1][0].replace("byte", "uint8").replace("char", "uint8"), None))
                return plain, np.array(plain, dtype=dtype)
            return plain, [o for _, o in pairs]
        raise NotImplementedError(nodetype)

    def message(self, name):
        _, fields = self.ts.fielddefs[name]
        plain, objs = {}, {}
        for fname, node in fields:
            plain[fname], objs[fname] = self.field(node)
        return plain, self.ts.types[name](**objs)


def to_plain(obj, ts):
    """A rosbags object (or field value) as a plain python tree."""
    if isinstance(obj, np.ndarray):
        return [to_plain(x, ts) for x in obj.tolist()]
    if isinstance(obj, list):
        return [to_plain(x, ts) for x in obj]
    if hasattr(obj, "__msgtype__"):
        _, fields = ts.fielddefs[obj.__msgtype__]
        return {f: to_plain(getattr(obj, f), ts) for f, _ in fields}
    return obj


def same(a, b, path="value"):
    """Equality where NaN equals NaN and -0.0 differs from 0.0 (bit-level float equality)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), f"{path}: fields {a.keys()} vs {b}"
        for k in a:
            same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{path}: length {len(a)} vs {len(b) if isinstance(b, list) else b}"
        for i, (x, y) in enumerate(zip(a, b)):
            same(x, y, f"{path}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        assert isinstance(b, (float, int)) and not isinstance(b, bool), f"{path}: {a!r} vs {b!r}"
        a, b = float(a), float(b)
        if a == a and b == b and a != b and float(np.float32(a)) == a:
            # A float32 field: our YAML prints its shortest float32 decimal, which reads back
            # as a nearby double; the float32 it names must be the same.
            b = float(np.float32(b))
        assert (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a) == math.copysign(1, b)), \
            f"{path}: {a!r} vs {b!r}"
    else:
        assert a == b and type(a) is type(b), f"{path}: {a!r} vs {b!r}"


@pytest.fixture(scope="module", params=[Stores.ROS2_HUMBLE, Stores.ROS2_JAZZY], ids=["humble", "jazzy"])
def typestore(request):
    return make_typestore(request.param)


TYPES = our_types()


def test_every_type_is_known_to_rosbags(typestore):
    missing = [t for t in TYPES if rosbags_name(t) not in typestore.fielddefs]
    assert not missing
    assert len(TYPES) >= 18


@pytest.mark.parametrize("ros_type", TYPES)
def test_bytes_equal_rosbags_and_values_round_trip(ros_type, typestore, cdr_tool):
    name = rosbags_name(ros_type)
    gen = Generator(typestore, random.Random(f"{ros_type}-{SAMPLES_PER_TYPE}"))
    samples = [gen.message(name) for _ in range(SAMPLES_PER_TYPE)]
    # The all-default value too (zeros, empty strings and sequences).
    default = typestore.types[name](**{f: gen.field(n)[1] for f, n in typestore.fielddefs[name][1]})
    samples.append((to_plain(default, typestore), default))

    text = yaml.dump_all([p for p, _ in samples], Dumper=yaml.CSafeDumper, allow_unicode=True)
    ours = cdr_tool("encode", ros_type, text)
    ours = [bytes.fromhex(h) for h in ours.split()]
    assert len(ours) == len(samples)
    for i, ((plain, obj), our_bytes) in enumerate(zip(samples, ours)):
        reference = bytes(typestore.serialize_cdr(obj, name))
        assert our_bytes == reference, f"sample {i}: ours {our_bytes.hex()} != rosbags {reference.hex()}"
        same(plain, to_plain(typestore.deserialize_cdr(our_bytes, name), typestore), f"sample {i}")

    for little_endian in (True, False):
        payloads = "\n".join(
            bytes(typestore.serialize_cdr(obj, name, little_endian=little_endian)).hex() for _, obj in samples)
        decoded = load_all(cdr_tool("decode", ros_type, payloads))
        assert len(decoded) == len(samples)
        for i, ((plain, _), back) in enumerate(zip(samples, decoded)):
            same(plain, back, f"{'LE' if little_endian else 'BE'} sample {i}")


@pytest.mark.parametrize("ros_type", TYPES)
def test_truncated_payloads_are_reported_not_crashed(ros_type, typestore, cdr_tool):
    name = rosbags_name(ros_type)
    gen = Generator(typestore, random.Random(ros_type))
    _, obj = gen.message(name)
    full = bytes(typestore.serialize_cdr(obj, name))
    cuts = sorted({0, 3, 4, len(full) // 2, len(full) - 1}) if len(full) > 5 else [0, 3]
    out = load_all(cdr_tool("decode", ros_type, "\n".join(full[:c].hex() or "00" for c in cuts)))
    assert len(out) == len(cuts)
    for cut, doc in zip(cuts, out):
        assert "error" in doc, f"a {cut}-byte prefix of {len(full)} decoded as {doc}"
