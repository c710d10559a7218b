"""The generated leaderboard site, built from the published results as
``acnomdp-leaderboard build`` builds it: at most 3 MB in all, and its largest page
loads in headless chromium in under 2 s, with no error, readable on a phone.

The build (~1 min on 2 cores: the bootstrap intervals of every entry on every track)
runs once, in a tmp dir; the tests are in the integration lane. The browser test skips
where chromium is not installed (``.ci/run`` installs it).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.devtools import DevTools, page_errors

pytestmark = pytest.mark.integration

MAX_SITE_BYTES = 3 * 1024 * 1024
MAX_LOAD_SECONDS = 2.0


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``build --track all`` on the published results (the CLI's default for build)."""
    pytest.importorskip("matplotlib", reason="the rasters are drawn with matplotlib")
    from leaderboard.evaluate import RESULTS_DIR, _tracks, build

    out = tmp_path_factory.mktemp("leaderboard")
    build(_tracks("all"), RESULTS_DIR, out)
    return out / "site"


def test_site_is_small(site: Path) -> None:
    """Every file of the site together is <= 3 MB (the SVG page was 57.8 MB)."""
    sizes = {p.name: p.stat().st_size for p in site.rglob("*") if p.is_file()}
    assert "index.html" in sizes
    assert sum(sizes.values()) <= MAX_SITE_BYTES, sizes


def _open(browser: DevTools, session: str, page: Path) -> None:
    browser.events.clear()
    browser.call("Page.navigate", session, url=page.as_uri())
    browser.wait_for("Page.loadEventFired", timeout=60)
    browser.drain(0.3)


def test_largest_page_loads_fast_and_cleanly(site: Path, browser: DevTools) -> None:
    """The largest page reaches its load event (images decoded) in < 2 s by the page's
    own navigation timing, with no console error or failed resource, a working table of
    contents and every raster image decoded."""
    from leaderboard.tracks import available_tracks

    page = max(site.rglob("*.html"), key=lambda p: p.stat().st_size)
    session = browser.open_tab()
    _open(browser, session, page)  # the first load of the page (nothing cached)
    assert page_errors(browser.events) == []
    timing = browser.evaluate(
        session,
        "(() => { const n = performance.getEntriesByType('navigation')[0];"
        " return [n.domContentLoadedEventEnd, n.loadEventEnd]; })()",
    )
    dom_ms, load_ms = timing
    print(
        f"{page.name}: {page.stat().st_size:,} bytes, DOMContentLoaded {dom_ms:.0f} ms, "
        f"load {load_ms:.0f} ms"
    )
    assert 0 < dom_ms <= load_ms < 1000 * MAX_LOAD_SECONDS, timing
    anchors = browser.evaluate(
        session, "[...document.querySelectorAll('nav#contents a')].map(a => a.hash)"
    )
    assert len(anchors) == len(available_tracks())
    missing = browser.evaluate(
        session,
        f"{anchors!r}.filter(h => !document.getElementById(h.slice(1)))",
    )
    assert missing == []
    images = browser.evaluate(
        session,
        "[...document.images].map(i => i.complete && i.naturalWidth > 0)",
    )
    assert images and all(images), images.count(False)


def test_page_fits_a_phone_screen(site: Path, browser: DevTools) -> None:
    """On a 390-pixel-wide screen the page itself does not scroll sideways: wide tables,
    plots and rasters scroll inside their own boxes."""
    page = site / "index.html"
    session = browser.open_tab()
    browser.call(
        "Emulation.setDeviceMetricsOverride",
        session,
        width=390,
        height=844,
        deviceScaleFactor=3,
        mobile=True,
    )
    _open(browser, session, page)
    assert page_errors(browser.events) == []
    widths = browser.evaluate(session, "[document.documentElement.scrollWidth, window.innerWidth]")
    assert widths[0] <= widths[1], widths
    # a link of the contents brings its track's section to the top of the screen
    last = browser.evaluate(session, "document.querySelector('nav#contents li:last-child a').hash")
    browser.evaluate(session, f"document.querySelector('a[href=\"{last}\"]').click(), 1")
    browser.drain(0.5)
    top = browser.evaluate(
        session, f"document.getElementById('{last[1:]}').getBoundingClientRect().top"
    )
    assert abs(top) < 5, (last, top)
