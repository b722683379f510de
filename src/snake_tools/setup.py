"""Packaging of snake_tools (ament_python; also installable with pip): see setup.cfg."""

from setuptools import setup

setup()
