"""The main job (scripts/run) as a new user sees it: a healthy run prints no warning and no
error, from our nodes or from the DDS stack underneath, and no line per episode (the
terminal holds the configuration, the progress and the final table)."""

import os
import re
import subprocess
from pathlib import Path

from conftest import ROOT, random_domain

NOISE = re.compile(r"\b(WARN|ERROR)\b|panicked|related_sample_identity|Inconsistent topic")


def test_main_job_prints_no_warning_or_error(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(random_domain()), PERNAV_OUT=str(tmp_path / "main"),
               PERNAV_PARAMS=str(ROOT / "tests/interop/main_job_small.yaml"),
               # The suite's binaries (every feature), not scripts/run's DDS-only build: that
               # would replace them under the Zenoh tests running beside this one.
               PERNAV_NO_BUILD="1")
    env.pop("RUST_LOG", None)
    done = subprocess.run(["bash", ROOT / "scripts/run"], env=env, capture_output=True, text=True, timeout=900)
    out = done.stdout + done.stderr
    assert done.returncode == 0, out[-4000:]
    assert "| corridor | 100 |" in out, out[-2000:]
    assert (tmp_path / "main/report/trajectories.png").exists()
    # It points at the GIF of one evaluation episode, drawn from its recording with the map.
    gif = next(line.split("gif: ", 1)[1] for line in done.stdout.splitlines() if line.startswith("gif: "))
    assert Path(gif).stat().st_size > 10_000 and (tmp_path / "main/eval.mcap").exists()
    noisy = [line for line in out.splitlines() if NOISE.search(line)]
    assert not noisy, "\n".join(noisy[:20])
    # Some 130 episodes run (training, validation, evaluation); sim_stub says each at debug.
    logged = [line for line in out.splitlines() if " INFO " in line]
    assert not any("new episode" in line for line in logged) and len(logged) < 30, "\n".join(logged[:40])
