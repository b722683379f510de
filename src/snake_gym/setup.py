"""Packaging of snake_gym (ament_python; also installable with pip): see setup.cfg."""

from setuptools import setup

setup()
