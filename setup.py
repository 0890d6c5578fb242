"""Package discovery, the one part of the build pyproject.toml cannot say: setuptools' ``find`` does not
combine with the ``vsrun.conf`` -> ``conf/`` mapping, and a hand-kept list once left two subpackages out
of the wheel. Every package under ``vsrun/`` is found; ``hydra_plugins`` is Hydra's namespace package
(no ``__init__.py``, so the other installed plugins stay visible), where Hydra looks for
``hydra/launcher=vsrun``."""

from setuptools import find_namespace_packages, find_packages, setup

setup(packages=[*find_packages(include=["vsrun", "vsrun.*"]), "vsrun.conf",
                *find_namespace_packages(include=["hydra_plugins.*"])])
