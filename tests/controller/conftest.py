"""Fixtures of the controller tests: head-file and trajectory writers, the default head's pty."""

from tests.harness.heads import head_file, jaw_csv
from tests.harness.sim import pty

__all__ = ["head_file", "jaw_csv", "pty"]
