"""Fixtures of the app-layer tests: the head-file and trajectory writers of the harness."""

from tests.harness.heads import head_file, jaw_csv

__all__ = ["head_file", "jaw_csv"]
