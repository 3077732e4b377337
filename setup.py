"""Package list for setuptools (metadata lives in pyproject.toml).

`models/` and `controllers/` are data folders at the repository top; they are installed as the
packages `drake_fold_models` and `drake_fold_controllers` (see `[tool.setuptools]` package-dir).
"""

from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["drake_fold", "drake_fold.*"])
    + ["drake_fold_models", "drake_fold_controllers"],
)
