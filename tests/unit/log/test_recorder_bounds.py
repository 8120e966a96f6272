"""What a recording holds in memory fills in the first minutes and then stays: the /reference/path trail keeps
the newest TRAIL_POSES poses (60 s of flight). (The chunk indexes' bound: tests/unit/log/test_mcap_writer.py.)"""

from __future__ import annotations

from pathlib import Path

from tiltlink.log.read import read_log
from tiltlink.log.recorder import Recorder
from tiltlink.log.trail import TRAIL_POSES, TRAIL_SAMPLE_NS


def test_the_trail_stops_growing_after_trail_poses(tmp_path: Path) -> None:
    path = tmp_path / "long.mcap"
    level = (1.0, 0.0, 0.0, 0.0)
    with Recorder(path, {"scenario": "bounds"}, chunk_size=1024) as rec:
        for k in range(2 * TRAIL_POSES):  # 120 s of poses, one per trail sample
            rec.pose(k * TRAIL_SAMPLE_NS, (0.01 * k, 0.0, 1.0), level, level)
    paths = read_log(path).messages("/reference/path")
    assert max(len(m["poses"]) for m in paths) == TRAIL_POSES
    assert paths[-1]["poses"][0]["position"]["x"] > 0.01 * (TRAIL_POSES - 10)  # the oldest ones were dropped
