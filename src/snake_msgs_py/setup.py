"""Packaging of snake_msgs_py (ament_python; also installable with pip)."""

import os
from glob import glob

from setuptools import find_packages, setup

package_name = "snake_msgs_py"

# Paths are relative to this file's folder: colcon and pip both run setup.py from there.
data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
    ("share/" + package_name, ["package.xml"]),
]
# Data folders of the package itself, installed into share/<pkg>/<folder> when present.
for folder in ("config",):
    files = sorted(f for f in glob(os.path.join(folder, "*")) if os.path.isfile(f))
    if files:
        data_files.append((os.path.join("share", package_name, folder), files))

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=data_files,
    # message definitions of types not on PyPI (msgdefs.FALLBACK_SHARE)
    package_data={package_name: ["share/*/msg/*.msg", "share/*/msg/*.json"]},
    # zstandard and lz4 come with mcap; rosbags gives the QoS policy table (bag/qos.py).
    install_requires=["mcap>=1.6", "PyYAML", "rosbags", "foxglove-sdk",
                      "foxglove-websocket"],
    python_requires=">=3.10",
    zip_safe=False,
    maintainer="Snake suite maintainers",
    maintainer_email="maintainers@example.org",
    description="Message helpers (conversions, bag I/O) of the wheeled snake suite.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            # "exe-name = module.path:function",
            "snake-bag = snake_msgs_py.bag_cli:main",
            "snake-foxglove = snake_msgs_py.foxglove_bridge:main",
            "snake-record = snake_msgs_py.recorder:main",
            "snake-replay = snake_msgs_py.replay:main",
        ],
    },
)
