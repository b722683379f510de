"""Packaging of snake_msgs_py (ament_python; also installable with pip): see setup.cfg."""

from setuptools import setup

setup()
