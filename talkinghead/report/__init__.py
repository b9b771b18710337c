"""The run report of ``say --report`` and ``GET /utterances/{id}``: one schema, one builder.

- :mod:`~talkinghead.report.schema`: the TypedDicts (:class:`Report`, :class:`Faults`,
  :class:`ServiceReport`) and :func:`~talkinghead.report.schema.mismatches`;
- :mod:`~talkinghead.report.counters`: :class:`Counters`, snapshots of the limiter's and the
  bus's counts, and their differences over a window of a run;
- :mod:`~talkinghead.report.build`: :func:`build_report`, :func:`write_report`,
  :func:`jsonable`, :func:`json_ready`, :func:`plan_fields`.
"""

from talkinghead.report.build import (
    SERVICE_TORQUE,
    build_report,
    json_ready,
    jsonable,
    plan_fields,
    write_report,
)
from talkinghead.report.counters import Counters
from talkinghead.report.schema import SERVICE_FIELDS, Faults, Report, ServiceReport

__all__ = [
    "SERVICE_FIELDS",
    "SERVICE_TORQUE",
    "Counters",
    "Faults",
    "Report",
    "ServiceReport",
    "build_report",
    "json_ready",
    "jsonable",
    "plan_fields",
    "write_report",
]
