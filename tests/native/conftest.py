"""The native engine's tests need the compiled extension (``wbc/native``).

``./dev`` builds it, so under ``./dev test`` (and in CI) it must be there: a
missing extension fails every test here, with the reason.  Set
``WBC_NATIVE_OPTIONAL=1`` to have them skip instead (e.g. on a machine without
a C++ compiler).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
OPTIONAL_ENV = "WBC_NATIVE_OPTIONAL"


def native_or_fail():
    import wbc.native as native

    if not native.available():
        reason = native.unavailable_reason()
        if os.environ.get(OPTIONAL_ENV) == "1":
            pytest.skip(f"{reason} (skipped: {OPTIONAL_ENV}=1)")
        pytest.fail(f"{reason}; set {OPTIONAL_ENV}=1 to skip the native tests instead",
                    pytrace=False)
    return native


@pytest.fixture(scope="session", autouse=True)
def native():
    # session scope: it runs before the module-scoped stacks that need the extension
    return native_or_fail()


@pytest.fixture
def root() -> Path:
    return ROOT


@pytest.fixture
def stack_yaml(tmp_path):
    """Write a stack YAML (text, robot path relative to the repo) and return its path."""

    def write(text: str, name: str = "stack.yaml") -> Path:
        p = tmp_path / name
        p.write_text(text.replace("ROBOT", str(ROOT / "robots" / "baxter.yaml")))
        return p

    return write
