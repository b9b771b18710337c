"""Fixtures of the app-layer tests: the controller tests' head-file and trajectory writers."""

from tests.controller.conftest import head_file, jaw_csv

__all__ = ["head_file", "jaw_csv"]
