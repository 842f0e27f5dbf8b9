"""One headless Chromium per test module (SwiftShader WebGL2); the tests skip, saying
why, where no Chromium is installed (``make chromium``)."""

from __future__ import annotations

import pytest

from leafwind._chromium import Chromium, ChromiumError, find_browser


@pytest.fixture(scope="module")
def browser():
    if find_browser() is None:
        pytest.skip("no Chromium: `make chromium` (apt-get install chromium-headless-shell)")
    try:
        b = Chromium(timeout=120)
    except ChromiumError as exc:
        pytest.skip(f"Chromium does not start here: {exc}")
    try:
        yield b
    finally:
        b.close()
