"""Shared fixtures.

GL tests (marker ``gl``) need an OpenGL 4.5 context (moderngl + EGL). Without one they are
skipped with the install hint on a user's machine, and FAIL in CI (environment CI=true), where
the parity tests must run for real.
"""

from __future__ import annotations

import os

import pytest


def running_in_ci() -> bool:
    """Whether the environment says CI (CI=true, as GitHub Actions, GitLab and .ci/run set it)."""
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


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
