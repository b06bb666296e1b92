"""The package installs with plain pip as an ament_python package would: console scripts and the data files that a
colcon/ament install expects (resource index marker, package.xml, config/)."""
from __future__ import annotations

import configparser
import subprocess
import sys
import zipfile

from conftest import ROOT


def test_wheel_carries_the_ament_data_files_and_console_scripts(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(tmp_path),
                    str(ROOT)], check=True, timeout=300, capture_output=True)
    wheel = next(tmp_path.glob("cinecopter_ros-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    data = [n.split(".data/data/", 1)[1] for n in names if ".data/data/" in n]
    assert "share/ament_index/resource_index/packages/cinecopter_ros" in data
    assert "share/cinecopter_ros/package.xml" in data
    assert "share/cinecopter_ros/config/drones/bebop2.yaml" in data
    assert "share/cinecopter_ros/config/plans/example1.yaml" in data
    assert "share/cinecopter_ros/config/fastdds.xml" in data
    assert "share/cinecopter_ros/config/fastdds_localhost.xml" in data
    assert any(n.startswith("cinecopter_ros/nodes/") for n in names)
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    scripts = configparser.ConfigParser()
    scripts.read_string(zipfile.ZipFile(wheel).read(entry).decode())
    console = dict(scripts["console_scripts"])
    assert console["cinecopter"] == "cinecopter_ros.cli.main:main"
    for node in ("flight_plan_server", "trajectory_planner", "mission_executor", "camera_controller",
                 "attitude_fusion", "simulator", "recorder", "player"):
        module = console[node].split(":")[0]
        assert (ROOT / (module.replace(".", "/") + ".py")).exists(), console[node]


def test_package_xml_is_format_3_ament_python():
    import xml.etree.ElementTree as ET

    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3" and root.findtext("name") == "cinecopter_ros"
    assert root.find("export").findtext("build_type") == "ament_python"
