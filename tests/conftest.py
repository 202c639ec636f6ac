"""The suite's one switch: LIPGL_REQUIRE_ALL=1 turns every skip into a failure.

On a developer's machine a test whose data or extra is missing skips with a
message (the real clips in ../shared/data, mediapipe, espeak-ng ...). CI sets
LIPGL_REQUIRE_ALL=1 (.ci/run): there everything is installed and the clips are
present, so a skip can only mean that something broke (a failed install, a
moved folder, a bad import caught by an importorskip) and must not pass
quietly. Under the switch each skip is reported as a failure whose message
repeats the skip's reason:

- ``pytest.skip(...)`` in a test or a fixture, ``importorskip`` inside a test,
  and ``skipif``/``skip`` marks (evaluated at setup): the test FAILS;
- a module-level ``pytest.importorskip`` or ``pytest.skip(allow_module_level=True)``:
  the module's collection report (a collection error, so pytest stops).

``xfail`` is not a skip and is left alone. tests/test_require_all.py runs pytest
on small files with and without the switch, so the switch cannot break unseen.
"""

from __future__ import annotations

import locale
import os
import resource
import signal

import pytest

ENV = "LIPGL_REQUIRE_ALL"


def _required() -> bool:
    return os.environ.get(ENV, "") == "1"


def _reason(report) -> str:
    """The skip's own message and place (pytest keeps (path, line, 'Skipped: why'))."""
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        path, line, why = longrepr
        return f"{why.removeprefix('Skipped: ')} ({path}:{line})"
    return str(longrepr)


def _fail(report) -> None:
    """Report a skip as a failure, the reason first (so pytest's one-line summary shows it)."""
    report.longrepr = f"skipped ({ENV}=1 fails it): {_reason(report)}"
    report.outcome = "failed"
    report.lipgl_required = True


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    report = yield
    if _required() and report.skipped and not hasattr(report, "wasxfail"):
        _fail(report)
    return report


@pytest.hookimpl(wrapper=True)
def pytest_make_collect_report(collector):
    report = yield
    if _required() and report.skipped:
        _fail(report)
    return report


def pytest_report_teststatus(report, config):
    """A skipif mark or a skipping fixture fails at setup, which pytest would call an
    ERROR: under the switch it is a FAILED test like any other skip."""
    if getattr(report, "lipgl_required", False) and report.when == "setup":
        return "failed", "F", "FAILED"
    return None


def pytest_report_header(config):
    if _required():
        return f"{ENV}=1: every skip is a failure"
    return None


@pytest.fixture
def ascii_locale():
    """The C locale, whose default text encoding is ASCII (as a Windows code page is not
    UTF-8): the file readers' tests check that they read UTF-8 whatever the locale."""
    old = locale.setlocale(locale.LC_CTYPE)
    locale.setlocale(locale.LC_CTYPE, "C")
    try:
        if locale.getpreferredencoding(False).lower().replace("-", "") == "utf8":
            pytest.skip("this Python reads text as UTF-8 whatever the locale")
        yield
    finally:
        locale.setlocale(locale.LC_CTYPE, old)


@pytest.fixture
def file_size_limit():
    """Set RLIMIT_FSIZE (soft) for this process, with SIGXFSZ ignored; restored after."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    old_handler = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)

    def limit(size: int) -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, hard))

    try:
        yield limit
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, old_handler)
