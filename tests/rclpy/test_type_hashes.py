"""The REP-2016 type hashes pernav's Zenoh keys carry (msgs/src/type_hash.rs) are the ones
rosidl gives the types: read from the ROS packages' own share/<pkg>/<kind>/<Type>.json (the
PyPI ROS wheels, and pernav_msgs, tf2_msgs and nav2_msgs as colcon built them into the same
venv). An action's services and feedback message are in its action's file
(`nav2_msgs/action/NavigateToPose_SendGoal` in `NavigateToPose.json`).

nav2_msgs is not on PyPI: tests/rclpy/nav2_msgs holds the definitions, written from Nav2's
interface. `NAV2_RELEASED` are the hashes rosidl computed from Nav2's own files at its Jazzy
(1.3.13) and Kilted (1.4.2) release tags: the same in both (the two differ only in
constants, which are not hashed), so the package here hashes as the released one."""

import json
import re
import sys
from pathlib import Path

from conftest import ROOT

TABLE = ROOT / "msgs/src/type_hash.rs"


def table() -> dict:
    pairs = re.findall(r'\(\s*"([a-z0-9_]+/(?:msg|srv|action)/[A-Za-z0-9_]+)",\s*"(RIHS01_[0-9a-f]{64})",?\s*\)',
                       TABLE.read_text())
    assert len(pairs) >= 12, "the table was not read"
    return dict(pairs)


NAV2_RELEASED = {
    "nav2_msgs/action/NavigateToPose": "RIHS01_a56dba8a3234a1215e610180dc703ae25bbf406dded8b54887891c9732857eab",
    "nav2_msgs/action/FollowPath": "RIHS01_9d95513552fb578cfb933d7e0160273911269cbdf4b348f1acb87d8a903b13cf",
    "nav2_msgs/msg/SpeedLimit": "RIHS01_83d8e4e842559f4d9a988b19d31b162216ec738536389f98438d1a166f91845a",
}


def file_of(share: Path, ros_type: str) -> Path:
    package, kind, name = ros_type.split("/")
    if kind == "action":
        name = name.split("_")[0]
    return share / package / kind / f"{name}.json"


def test_every_hash_is_the_one_rosidl_wrote():
    share = Path(sys.prefix) / "share"
    for ros_type, hash_string in table().items():
        description = json.loads(file_of(share, ros_type).read_text())
        rosidl = {h["type_name"]: h["hash_string"] for h in description["type_hashes"]}
        assert rosidl[ros_type] == hash_string, ros_type


def test_nav2_msgs_here_hash_as_nav2s_released_files():
    share = Path(sys.prefix) / "share"
    for ros_type, released in NAV2_RELEASED.items():
        description = json.loads(file_of(share, ros_type).read_text())
        rosidl = {h["type_name"]: h["hash_string"] for h in description["type_hashes"]}
        assert rosidl[ros_type] == released, ros_type
