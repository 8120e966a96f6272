"""``layouts/tiltlink.json``: the layout a user imports once into Foxglove / Lichtblick (Layouts -> Import
from file). Checked against the import format (Lichtblick's ``LayoutData``: ``configById``, a react-mosaic
``layout`` tree, ``globalVariables``, ``userNodes``, ``playbackConfig``) and against a recorded demo: every
panel in the tree has its config, every plotted message path names a recorded channel and a numeric or boolean
field of its schema, and the 3D panel's topics and frames are the ones the recorder writes."""

from __future__ import annotations

import json
import re
from typing import Any

import pytest

from tests.harness.paths import ROOT
from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.log.read import LogFile, read_log
from tiltlink.log.recorder import Recorder

LAYOUT = ROOT / "layouts" / "tiltlink.json"
PANEL_TYPES = {"3D", "Plot", "RosOut"}  # Foxglove's panel type ids: 3D, Plot, Log (RosOut)


@pytest.fixture(scope="module")
def layout() -> dict[str, Any]:
    return json.loads(LAYOUT.read_text())


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> LogFile:
    path = tmp_path_factory.mktemp("layout") / "demo.mcap"
    with Recorder(path, demo_metadata()) as rec:
        demo_flight(rec, cycles=300)
    return read_log(path)


def _leaves(node: Any) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert set(node) <= {"first", "second", "direction", "splitPercentage"}, node
    assert node["direction"] in ("row", "column") and 0 < node.get("splitPercentage", 50) < 100
    return _leaves(node["first"]) + _leaves(node["second"])


def _field_schema(schema: dict[str, Any], path: str) -> dict[str, Any]:
    """The schema node a message path (``pos[0]``, ``pose.position.x``) reaches; KeyError when it does not."""
    node = schema
    for part in path.split("."):
        m = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)", part)
        assert m, part
        node = node["properties"][m.group(1)]
        for _ in re.findall(r"\[\d+\]", m.group(2)):
            assert node["type"] == "array"
            node = node["items"]
    return node


def test_layout_has_the_import_format(layout: dict[str, Any]) -> None:
    assert set(layout) == {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"}
    assert isinstance(layout["globalVariables"], dict) and isinstance(layout["userNodes"], dict)
    assert layout["playbackConfig"]["speed"] == 1
    leaves = _leaves(layout["layout"])
    assert sorted(leaves) == sorted(layout["configById"])  # every panel placed once, with a config
    for panel_id in leaves:
        kind, _, suffix = panel_id.partition("!")
        assert kind in PANEL_TYPES and suffix, panel_id


def test_every_plotted_path_is_a_recorded_numeric_field(layout: dict[str, Any], demo: LogFile) -> None:
    plots = {k: v for k, v in layout["configById"].items() if k.startswith("Plot!")}
    assert {"Plot!attitude_errors", "Plot!rates", "Plot!rotor_thrusts", "Plot!saturation"} <= set(plots)
    for panel_id, config in plots.items():
        assert config["paths"], panel_id
        for series in config["paths"]:
            topic, _, field = series["value"].partition(".")
            assert topic in demo.channels and demo.counts()[topic] > 0, series["value"]
            schema = demo.channels[topic].schema
            assert schema is not None
            node = _field_schema(schema, field)
            assert node["type"] in ("number", "integer", "boolean"), series["value"]
            assert series["enabled"] and series["timestampMethod"] in ("receiveTime", "headerStamp")


def test_3d_panel_shows_the_recorded_frames_and_poses(layout: dict[str, Any], demo: LogFile) -> None:
    three_d = layout["configById"]["3D!tiltlink"]
    for topic in three_d["topics"]:
        assert demo.channels[topic].schema_name.startswith("foxglove."), topic
        assert demo.counts()[topic] > 0, topic
    assert three_d["topics"]["/reference/path"]["type"] == "line"  # the trail drawn as a line, not axes
    tf = demo.messages("/tf")[0]
    frames = {tf["parent_frame_id"], tf["child_frame_id"]}
    assert three_d["followTf"] in frames and {f"frame:{f}" for f in frames} == set(three_d["transforms"])
    assert demo.messages("/setpoint")[0]["frame_id"] == demo.messages("/reference/path")[0]["frame_id"] == "world"
    assert layout["configById"]["RosOut!events"]["topicToRender"] == "/events"
