"""Packaging of snake_controller_example (ament_python; also installable with pip): setup.cfg."""

from setuptools import setup

setup()
