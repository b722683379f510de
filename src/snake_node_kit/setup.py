"""Packaging of snake_node_kit (ament_python; also installable with pip): see setup.cfg."""

from setuptools import setup

setup()
