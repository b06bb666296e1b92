"""The Foxglove layout (config/foxglove/cinecopter.json) is the one the SDK's layout types build, and every topic it
reads is one the graph publishes (or one of its own user scripts' outputs)."""
from __future__ import annotations

import json
import re

from conftest import ROOT
from cinecopter_ros.viz.foxglove_layout import LAYOUT_FILE, layout_json

# interfaces.md §2: the topics the layout may read
GRAPH_TOPICS = {"/flight_plan/markers", "/trajectory/path", "/trajectory/active", "/mission/flat_setpoint",
                "/drone/odom", "/camera/pose", "/camera/zoom", "/camera/reference", "/tf", "/tf_static",
                "/targets/walker/pose"}  # the example subject's (§2.2: /targets/NAME/pose)


def _panels(node):
    if node.get("type") == "panel":
        yield node
    for item in node.get("items", []) + node.get("tabs", []):
        yield from _panels(item["content"])


def test_committed_layout_is_current():
    committed = (ROOT / "config" / "foxglove" / LAYOUT_FILE).read_text()
    assert committed == layout_json("bebop2"), "regenerate: python -m cinecopter_ros.viz.foxglove_layout"


def test_layout_reads_only_graph_topics_and_has_the_panels():
    doc = json.loads(layout_json("bebop2"))
    scripts = doc["userScripts"]
    outputs = {re.search(r'export const output = "([^"]+)"', s["sourceCode"]).group(1) for s in scripts.values()}
    inputs = set()
    for s in scripts.values():
        inputs |= set(json.loads(re.search(r"export const inputs = (\[[^\]]*\])", s["sourceCode"]).group(1)))
    assert inputs <= GRAPH_TOPICS, inputs - GRAPH_TOPICS
    panels = list(_panels(doc["content"]))
    kinds = [p["panelType"] for p in panels]
    assert kinds.count("ThreeDee") == 1 and kinds.count("Plot") == 4, kinds
    scene = next(p for p in panels if p["panelType"] == "ThreeDee")["config"]
    assert scene["fixedFrame"] == "map"
    assert {"/flight_plan/markers", "/trajectory/path", "/camera/pose", "/targets/walker/pose"} <= set(scene["topics"])
    for topic in scene["topics"]:
        assert topic in GRAPH_TOPICS | outputs, topic
    plotted = {p_["value"].split(".")[0] for p in panels if p["panelType"] == "Plot" for p_ in p["config"]["paths"]}
    assert plotted <= GRAPH_TOPICS | outputs, plotted - GRAPH_TOPICS - outputs
    titles = " ".join(p.get("title", "") for p in panels)
    for what in ("ν", "tracking error", "20°/s", "zoom"):
        assert what in titles, (what, titles)
    # the camera-rate bound and the frustum come from the profile (bebop2: 20°/s)
    assert "const LIMIT_DEG_S = 20.0" in scripts["camera_rate"]["sourceCode"]
