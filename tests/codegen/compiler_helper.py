"""The C compiler the export tests build with: skip with the reason when there is none, except under CI=true
(where ``.ci/run`` installs gcc, a missing compiler is a failure)."""

from __future__ import annotations

import os
import shutil

import pytest

from shaketable.codegen import find_compiler


def compiler() -> list[str]:
    """The compiler's command, or skip (fail under CI=true) saying why."""
    cc = find_compiler()
    if cc is None:
        reason = "no C compiler (CC unset, no gcc, cc or clang on the path): the C export is not built"
        if os.environ.get("CI") == "true":
            pytest.fail(reason + " (CI=true: .ci/run installs gcc)")
        pytest.skip(reason)
    return cc


def compilers() -> list[list[str]]:
    """gcc and clang, those present (at least the default compiler)."""
    found = [[path] for path in (shutil.which("gcc"), shutil.which("clang")) if path]
    return found or [compiler()]
