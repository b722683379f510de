"""Packaging of snake_study (ament_python; also installable with pip): see setup.cfg."""

from setuptools import setup

setup()
