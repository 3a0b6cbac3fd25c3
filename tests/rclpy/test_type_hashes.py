"""The REP-2016 type hashes pernav's Zenoh keys carry (msgs/src/type_hash.rs) are the ones
rosidl gives the types: read from the ROS packages' own share/<pkg>/<kind>/<Type>.json (the
PyPI ROS wheels, and pernav_msgs as colcon built it into the same venv)."""

import json
import re
import sys
from pathlib import Path

from conftest import ROOT

TABLE = ROOT / "msgs/src/type_hash.rs"


def table() -> dict:
    pairs = re.findall(r'\(\s*"([a-z0-9_]+/(?:msg|srv)/[A-Za-z0-9]+)",\s*"(RIHS01_[0-9a-f]{64})",?\s*\)',
                       TABLE.read_text())
    assert len(pairs) >= 12, "the table was not read"
    return dict(pairs)


def test_every_hash_is_the_one_rosidl_wrote():
    share = Path(sys.prefix) / "share"
    for ros_type, hash_string in table().items():
        description = json.loads((share / f"{ros_type}.json").read_text())
        rosidl = {h["type_name"]: h["hash_string"] for h in description["type_hashes"]}
        assert rosidl[ros_type] == hash_string, ros_type
