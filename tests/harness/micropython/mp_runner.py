# ruff: noqa: B905, SIM105 - MicroPython code: no zip(strict=), no contextlib there
"""Runs the test functions of one module inside MicroPython and prints one result a line.

Loaded by harness.py after it has written the firmware package, the shims and
the test module into MicroPython's virtual filesystem. Each result line is
``@@RESULT {"test": name, "case": index, "outcome": "passed"|"failed"|"skipped", "detail": ...}``
and the run ends with ``@@DONE``; a crash before that is a failure on the CPython side.
"""

import io
import json
import sys

import pytest


def _cases(fn):
    """Keyword-argument dicts for every parametrized case (one empty dict when none)."""
    cases = [{}]
    for names, values in pytest.PARAMS.get(fn, []):
        expanded = []
        for value in values:
            if isinstance(value, pytest._Param):
                value = value.values
            if len(names) == 1:
                value = (value,)
            for case in cases:
                new = dict(case)
                for name, item in zip(names, value):
                    new[name] = item
                expanded.append(new)
        cases = expanded
    return cases


def _report(name, index, outcome, detail=""):
    line = {"test": name, "case": index, "outcome": outcome, "detail": detail}
    print("@@RESULT " + json.dumps(line))


def _describe(exc):
    buf = io.StringIO()
    sys.print_exception(exc, buf)
    return buf.getvalue()


def _build_fixtures(module, names):
    """Call the module's fixtures in order; returns (values, generators to finish)."""
    values = {}
    teardown = []
    for name, args in names:
        fn = getattr(module, name)
        value = fn(**{k: values[k] for k in args})
        if type(value).__name__ == "generator":
            teardown.append(value)
            value = next(value)
        values[name] = value
    return values, teardown


def run_module(module_name, plan):
    """Run every ``test*`` function of ``module_name`` as ``plan`` (from the CPython side) says."""
    module = __import__(module_name)
    names = sorted(n for n in dir(module) if n.startswith("test"))
    for name in names:
        fn = getattr(module, name)
        if not callable(fn) or isinstance(fn, type):
            continue
        how = plan.get(name, {})
        if "skip" in how:
            _report(name, 0, "skipped", how["skip"])
            continue
        if fn in pytest.SKIPS:
            _report(name, 0, "skipped", pytest.SKIPS[fn])
            continue
        fixtures = how.get("fixtures", [])
        args = how.get("args", [])
        for index, kwargs in enumerate(_cases(fn)):
            teardown = []
            try:
                values, teardown = _build_fixtures(module, fixtures)
                for arg in args:
                    kwargs[arg] = values[arg]
                fn(**kwargs)
            except pytest.Skipped as exc:
                _report(name, index, "skipped", str(exc))
            except Exception as exc:  # every failure is reported, the run goes on
                _report(name, index, "failed", _describe(exc))
            else:
                _report(name, index, "passed")
            for gen in teardown:
                try:
                    next(gen)
                except StopIteration:
                    pass
    print("@@DONE")
