"""Package discovery, the one part of the build pyproject.toml cannot say: setuptools' ``find`` does not
combine with the ``vsrun.conf`` -> ``conf/`` mapping, and a hand-kept list once left two subpackages out
of the wheel. Every package under ``vsrun/`` is found."""

from setuptools import find_packages, setup

setup(packages=[*find_packages(include=["vsrun", "vsrun.*"]), "vsrun.conf"])
