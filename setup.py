"""Package layout: r2r_toolkit/ as is, cli/ as r2r_cli, conf/ (Hydra configs) as r2r_conf."""

from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["r2r_toolkit", "r2r_toolkit.*"]) + ["r2r_cli", "r2r_conf"],
    package_dir={"r2r_cli": "cli", "r2r_conf": "conf"},
)
