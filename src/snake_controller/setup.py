"""Packaging of snake_controller (ament_python; also installable with pip)."""

from setuptools import find_packages, setup

package_name = "snake_controller"

# Paths are relative to this file's folder: colcon and pip both run setup.py from there.
data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
    ("share/" + package_name, ["package.xml"]),
]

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
    description="ROS 2 controller nodes of the wheeled snake robot.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "controller = snake_controller.node:main",
            "manipulability = snake_controller.manipulability_node:main",
        ],
    },
)
