"""Headless Chromium for the browser tests: Debian's ``chromium`` driven by Playwright.

No browser is downloaded: Playwright launches the system executable (``CHROMIUM``, default
``/usr/bin/chromium``, installed by ``.ci/run``). Locally, a machine without it skips the browser
tests with the reason; with ``SITL_REQUIRE_BROWSER=1`` (``.ci/run`` sets it) a missing browser
fails them instead, so CI cannot go green by skipping.

Pages run offline: every request to a host other than 127.0.0.1 is answered here with an empty
204 (rerun's web viewer asks for Google fonts, its release feed and its telemetry endpoint; on a
machine without network those would fail in the console whatever our code does). The answered
URLs are kept in :attr:`Browser.external`, so a test can say what went out.
"""

from __future__ import annotations

import base64
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
# what works in this container and on a CI runner: no sandbox (root in Docker), no GPU (WebGL falls
# back to SwiftShader through ANGLE), nothing that phones home
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
)
LOCAL = ("http://127.0.0.1", "file://", "data:", "blob:", "about:")


def browser_or_skip() -> None:
    """Skip (locally) or fail (``SITL_REQUIRE_BROWSER=1``) when Chromium or Playwright is missing."""
    missing = []
    if not (Path(CHROMIUM).is_file() and os.access(CHROMIUM, os.X_OK)):
        missing.append(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        missing.append("no playwright (pip install -e '.[test]')")
    if missing:
        reason = "browser tests need headless Chromium: " + "; ".join(missing)
        if os.environ.get("SITL_REQUIRE_BROWSER") == "1":
            pytest.fail(reason)
        pytest.skip(reason)


@dataclass
class Page:
    """One open page and what its console said."""

    page: Any
    console: list[tuple[str, str]] = field(default_factory=list)
    _cdp: Any = None

    def errors(self) -> list[str]:
        """Console errors and uncaught exceptions."""
        return [text for kind, text in self.console if kind in ("error", "pageerror")]

    def screenshot(self, path: str | Path | None = None, full_page: bool = False) -> np.ndarray:
        """A screenshot as an (h, w, 3) uint8 array (also saved to ``path`` when given).

        The viewport is captured through the DevTools protocol (``Page.captureScreenshot``): it
        takes what is on screen now, where Playwright's own screenshot waits for the page to be
        "stable", which a WebGL app that keeps drawing is not (20-30 s on SwiftShader here).
        ``full_page`` (a long report) goes through Playwright.
        """
        if full_page:
            png = self.page.screenshot(full_page=True)
        else:
            if self._cdp is None:
                self._cdp = self.page.context.new_cdp_session(self.page)
            png = base64.b64decode(self._cdp.send("Page.captureScreenshot", {"format": "png"})["data"])
        if path is not None:
            Path(path).write_bytes(png)
        return png_pixels(png)


@dataclass
class Browser:
    """A running headless Chromium with a fresh profile."""

    context: Any
    external: list[str] = field(default_factory=list)

    def open(self, url: str, wait_until: str = "load") -> Page:
        page = self.context.new_page()
        p = Page(page)
        page.on("console", lambda m: p.console.append((m.type, m.text)))
        page.on("pageerror", lambda e: p.console.append(("pageerror", str(e))))
        page.goto(url, wait_until=wait_until)
        return p

    def _answer_external(self, route: Any) -> None:
        url = route.request.url
        if url.startswith(LOCAL):
            route.continue_()
        else:
            self.external.append(url)
            route.fulfill(status=204, body="")


@contextmanager
def chromium(width: int = 1400, height: int = 900) -> Iterator[Browser]:
    """Headless Chromium (see the module docstring); the profile is deleted afterwards."""
    browser_or_skip()
    from playwright.sync_api import sync_playwright

    profile = tempfile.mkdtemp(prefix="sitl-chromium-")
    try:
        with sync_playwright() as pw:
            ctx = pw.chromium.launch_persistent_context(
                profile,
                executable_path=CHROMIUM,
                args=list(CHROMIUM_FLAGS),
                headless=True,
                viewport={"width": width, "height": height},
            )
            b = Browser(ctx)
            ctx.route("**/*", b._answer_external)
            try:
                yield b
            finally:
                ctx.close()
    finally:
        shutil.rmtree(profile, ignore_errors=True)


def png_pixels(png: bytes) -> np.ndarray:
    """Decode a PNG to an (h, w, 3) uint8 array (Pillow: installed with matplotlib, in ``.[test]``)."""
    import io

    from PIL import Image

    with Image.open(io.BytesIO(png)) as im:
        return np.asarray(im.convert("RGB"))
