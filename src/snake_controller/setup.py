"""Packaging of snake_controller (ament_python; also installable with pip): see setup.cfg."""

from setuptools import setup

setup()
