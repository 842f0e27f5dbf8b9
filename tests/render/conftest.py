"""One GL context for the render tests; golden images regenerate with
``LEAFWIND_REGEN_GOLDEN=1`` or ``pytest --regen-golden``."""

from __future__ import annotations

import os

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--regen-golden", action="store_true", help="rewrite golden PNGs")


@pytest.fixture(scope="session")
def regen(request: pytest.FixtureRequest) -> bool:
    return bool(request.config.getoption("--regen-golden")
                or os.environ.get("LEAFWIND_REGEN_GOLDEN"))


@pytest.fixture(scope="session")
def scene():
    from leafwind.scene import Scene, SceneConfig

    # The single leaf, every key at its default (the paper's setting; the embedded
    # default scene is a branch, tested by the examples and the CLI).
    return Scene(SceneConfig())
