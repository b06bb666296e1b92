"""ament_python package cinecopter_ros; also installable with plain pip (`pip install .`)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "cinecopter_ros"

NODES = {
    "flight_plan_server": "cinecopter_ros.nodes.flight_plan_server:main",
    "trajectory_planner": "cinecopter_ros.nodes.trajectory_planner:main",
    "mission_executor": "cinecopter_ros.nodes.mission_executor:main",
    "camera_controller": "cinecopter_ros.nodes.camera_controller:main",
    "attitude_fusion": "cinecopter_ros.nodes.attitude_fusion_node:main",
    "simulator": "cinecopter_ros.nodes.simulator:main",
    "recorder": "cinecopter_ros.nodes.recorder_node:main",
    "player": "cinecopter_ros.nodes.player_node:main",
    "foxglove_bridge": "cinecopter_ros.nodes.foxglove_bridge:main",
    "target_node": "cinecopter_ros.nodes.target_node:main",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, PACKAGE + ".*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*.yaml") + glob("config/*.xml")),
        ("share/" + PACKAGE + "/config/drones", glob("config/drones/*.yaml")),
        ("share/" + PACKAGE + "/config/plans", glob("config/plans/*.yaml")),
        ("share/" + PACKAGE + "/config/foxglove", glob("config/foxglove/*.json")),
        ("share/" + PACKAGE + "/config/subjects", glob("config/subjects/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="cinecopter developers",
    maintainer_email="dev@cinecopter.org",
    description="Cinematographic flight plans for a camera quadrotor on ROS 2 Jazzy",
    license="Apache-2.0",
    python_requires=">=3.11",
    entry_points={
        "console_scripts": ["cinecopter = cinecopter_ros.cli.main:main"]
        + [f"{name} = {target}" for name, target in NODES.items()],
    },
)
