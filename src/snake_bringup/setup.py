"""Packaging of snake_bringup (ament_python; also installable with pip)."""

import os
from glob import glob

from setuptools import find_packages, setup

package_name = "snake_bringup"

# Paths are relative to this file's folder: colcon and pip both run setup.py from there.
data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
    ("share/" + package_name, ["package.xml"]),
]
# Data folders of the package itself, installed into share/<pkg>/<folder> when present.
for folder in ("config", "launch"):
    files = sorted(f for f in glob(os.path.join(folder, "*")) if os.path.isfile(f))
    if files:
        data_files.append((os.path.join("share", package_name, folder), files))

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=data_files,
    install_requires=[],
    python_requires=">=3.10",
    zip_safe=False,
    maintainer="Snake suite maintainers",
    maintainer_email="maintainers@example.org",
    description="Application layer of the wheeled snake suite: experiment, report, figures, "
                "bring-up, goal and maps commands.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "snake-bringup = snake_bringup.bringup:main",
            "snake-composed = snake_bringup.composed:main",
            "snake-experiment = snake_bringup.experiment:main",
            "snake-goal = snake_bringup.goal_cli:main",
            "snake-maps = snake_bringup.maps_cli:main",
            "snake-realtime = snake_bringup.rt_edge:main",
            "snake-report = snake_bringup.report:main",
            "snake-sweep = snake_bringup.sweep:main",
        ],
    },
)
