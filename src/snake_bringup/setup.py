"""Packaging of snake_bringup (ament_python; also installable with pip): see setup.cfg."""

from setuptools import setup

setup()
