"""ament_python package msfi_ros: installs msfi_core (plain Python) and msfi_ros (the node)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "msfi_ros"

setup(
    name=PACKAGE,
    version="0.5.0",
    packages=find_packages(include=["msfi_core", "msfi_core.*", "msfi_ros", "msfi_ros.*"]),
    package_data={"msfi_core": ["data/*.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="msfi_ros developers",
    maintainer_email="msfi-ros@example.com",
    description="Multi-satellite flyby inspection planner (ROS 2 node and plain Python core).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "planner = msfi_ros.planner_node:main",
            "planner_lifecycle = msfi_ros.lifecycle:main_lifecycle",
            "msfi-replay = msfi_ros.replay:main",
            "msfi-demo = msfi_ros.demo:main",
            "msfi = msfi_core.cli:main",
        ],
    },
)
