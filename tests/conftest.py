"""Shared fixtures and the CI rules.

GL tests (marker ``gl``) need an OpenGL 4.5 context (moderngl + EGL). Without one they are
skipped with the install hint on a user's machine, and FAIL in CI (environment CI=true), where
the parity tests must run for real.

In CI (:func:`softraster.testing.running_in_ci`: CI=true, 1 or yes) nothing may skip: every skip
(a missing shared mesh, the report, matplotlib, OpenGL) is turned into a failure that says why,
and Hypothesis runs derandomized (the "ci" profile: the same examples on every run, no example
database), so that a CI failure reproduces.
"""

from __future__ import annotations

import signal

import pytest

from softraster.testing import running_in_ci

if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    # pytest started as a background job of a non-interactive shell (``cmd &``) inherits SIGINT
    # ignored, and so would every command the Ctrl-C tests start (a Python process keeps an
    # inherited SIG_IGN): they would run to the end instead of stopping with status 130. Python's
    # own handler here; the processes started from here then get the default, as from a terminal.
    signal.signal(signal.SIGINT, signal.default_int_handler)
for _name in ("SIGTERM", "SIGHUP"):
    # the same for pytest started under nohup (SIGHUP ignored) or ``trap '' TERM``: softraster keeps
    # an inherited SIG_IGN of these (softraster.cli.STOP_SIGNALS), so the tests of the stop signals
    # start from the default, as in a terminal (the nohup test sets SIG_IGN itself)
    if hasattr(signal, _name) and signal.getsignal(getattr(signal, _name)) is signal.SIG_IGN:
        signal.signal(getattr(signal, _name), signal.SIG_DFL)

if running_in_ci():
    from hypothesis import settings

    settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
    settings.load_profile("ci")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Under CI=true a skipped test is a failed one (an expected failure, xfail, stays one)."""
    outcome = yield
    report = outcome.get_result()
    if report.skipped and not hasattr(report, "wasxfail") and running_in_ci():
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"CI=true: tests must not skip in CI, and this one skipped: {reason}"


@pytest.fixture(scope="session")
def gl_context():
    """The process's softraster.gl context; skip (user machine) or fail (CI) when there is none."""
    from softraster.errors import GLUnavailableError
    from softraster.gl import gl_context as make_context

    try:
        return make_context()
    except GLUnavailableError as error:
        if running_in_ci():
            pytest.fail(f"CI=true but OpenGL is unavailable, GL tests must not skip in CI: {error}", pytrace=False)
        pytest.skip(f"OpenGL unavailable: {error}")


@pytest.fixture(autouse=True)
def _gl_marker_needs_context(request):
    """Tests marked ``gl`` get the context (and its skip-or-fail) without asking for it."""
    if request.node.get_closest_marker("gl") is not None:
        request.getfixturevalue("gl_context")
