"""The documentation site builds with warnings as errors and its pages load cleanly.

The build (``sphinx-build -W --keep-going``) runs once per session into a tmp dir;
skipped when the ``docs`` extra is not installed (``.[all]`` includes it). The pages
are opened in Debian's headless chromium through the DevTools protocol over a pipe,
which reports every uncaught exception, ``console.error`` and failed resource load.
"""

from __future__ import annotations

import functools
import http.server
import importlib.util
import os
import re
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.devtools import DevTools, page_errors

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

for _module in ("sphinx", "furo", "myst_parser"):
    pytest.importorskip(_module, reason="the docs extra is not installed (pip install -e .[docs])")


#: The tests of the built site: a Sphinx build (~45 s), in the integration lane.
sphinx_build = pytest.mark.integration


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Build the site once; any Sphinx warning fails the build."""
    out = tmp_path_factory.mktemp("docs") / "html"
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", DOCS, out],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
        env={**os.environ, "PYTHONHASHSEED": "0"},
    )
    assert proc.returncode == 0, f"sphinx-build failed:\n{proc.stdout}\n{proc.stderr}"
    assert proc.stderr.strip() == "", proc.stderr
    return out


@sphinx_build
def test_build_leaves_the_tree_clean(site: Path) -> None:
    """Generated sources go under the build dir, never into docs/."""
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    status = subprocess.run(
        ["git", "status", "--porcelain", "--ignored", "--", "docs"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=True,
    ).stdout
    assert "generated" not in status and ".doctrees" not in status, status
    assert (site / ".doctrees" / "generated-sources" / "environments" / "index.md").is_file()


@sphinx_build
def test_one_page_per_registered_id(site: Path) -> None:
    """Every registered id has its page, listed on the environments index."""
    from tests.utils import ALL_IDS, task_of

    index = (site / "environments" / "index.html").read_text()
    for name in (task_of(env_id).name for env_id in ALL_IDS):
        page = site / "environments" / f"{name}.html"
        assert page.is_file(), name
        assert f'href="{name}.html"' in index, name
    pong = (site / "environments" / "Pong.html").read_text()
    assert "ALE/Pong-v5" in pong and "0.001" in pong and "frameskip" in pong
    cartpole = (site / "environments" / "CartPole.html").read_text()
    assert "Discrete(4)" in cartpole and "Discrete(6)" in cartpole


@sphinx_build
def test_api_reference_covers_the_packages(site: Path) -> None:
    """autodoc rendered the public classes of every package."""
    expected = {
        "acnomdp_envs": ["acnomdp_envs.MeasureWrapper", "acnomdp_envs.EpisodeGroundTruth"],
        "acnomdp_envs.vector": ["acnomdp_envs.vector.ACNOMDPVectorWrapper"],
        "leaderboard": ["leaderboard.tracks.Track", "leaderboard.protocol.build_agent"],
    }
    if importlib.util.find_spec("torch") is not None:  # else the page says what to install
        expected["baselines"] = ["baselines.dmsoa.DMSOA", "baselines.osmboa.OSMBOA"]
    for page, ids in expected.items():
        text = (site / "api" / f"{page}.html").read_text()
        for object_id in ids:
            assert f'id="{object_id}"' in text, (page, object_id)
    assert (site / "api" / "acnomdp_envs.multiagent.html").is_file()


@sphinx_build
def test_semantics_figure_is_drawn_from_a_rollout(site: Path) -> None:
    """The timeline figure is inline SVG with the rewards the env paid (c = 1.1, r = 1)."""
    text = (site / "semantics.html").read_text()
    svg = re.search(r'<svg[^>]*aria-label="Timelines.*?</svg>', text, flags=re.S)
    assert svg is not None
    assert svg.group(0).count(">1.1<") >= 3 and "3.2" in svg.group(0)


@sphinx_build
def test_leaderboard_pages(site: Path) -> None:
    """The leaderboard page, the generated track table and the generated static page."""
    from leaderboard.tracks import available_tracks

    tracks = (site / "leaderboard" / "tracks.html").read_text()
    for name in available_tracks():
        assert name in tracks
    # the leaderboard's page, built from the published results into the output
    board = (site / "leaderboard-site" / "index.html").read_text()
    assert '<nav id="contents">' in board and "data:image/png;base64," in board
    assert len(board.encode()) <= 3 * 1024 * 1024
    assert "cartpole-paper" in (site / "leaderboard" / "index.html").read_text()


def test_no_reference_outside_the_repository() -> None:
    """The docs, README and CONTRIBUTING name no file outside the repository."""
    files = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *DOCS.rglob("*.md"), *DOCS.rglob("*.py")]
    outside = re.compile(r"shared/|(?<![\w-])paper/|\bREFERENCE\b")
    for path in files:
        found = outside.findall(path.read_text())
        assert not found, f"{path.relative_to(ROOT)} mentions {found}"


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: Any) -> None:
        pass


@pytest.fixture(scope="module")
def served(site: Path) -> Iterator[str]:
    """The site over HTTP on the loopback (search fetches pages, which file:// forbids)."""
    handler = functools.partial(_QuietHandler, directory=str(site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10)


PAGES = {
    "index.html": "acnomdp-envs",
    "getting-started.html": "The two commands",
    "semantics.html": "What is paid",
    "environments/index.html": "ACNOMDP-LunarLander-v0",
    "environments/Pong.html": "ALE/Pong-v5",
    "api/acnomdp_envs.html": "MeasureWrapper",
    "api/leaderboard.html": "build_agent",
    "leaderboard/index.html": "cartpole-paper",
}


@sphinx_build
def test_pages_render_in_headless_chromium(served: str, browser: DevTools) -> None:
    """Each page loads with no console error, uncaught exception or failed resource."""
    session = browser.open_tab()
    for page, expected in PAGES.items():
        browser.events.clear()
        browser.call("Page.navigate", session, url=f"{served}/{page}")
        browser.wait_for("Page.loadEventFired", timeout=60)
        browser.drain(0.3)
        assert page_errors(browser.events) == [], page
        text = browser.evaluate(session, "document.body.innerText")
        assert expected in text, page
        if page == "semantics.html":  # the inline figure is laid out
            svg = browser.evaluate(
                session, "document.querySelector('.acnomdp-timeline svg').getBBox().width"
            )
            assert svg > 500


@sphinx_build
def test_search_finds_an_api_object(served: str, browser: DevTools) -> None:
    """The search page loads its index and finds MeasureWrapper, with no console error."""
    session = browser.open_tab()
    browser.events.clear()
    browser.call("Page.navigate", session, url=f"{served}/search.html?q=MeasureWrapper")
    browser.wait_for("Page.loadEventFired", timeout=60)
    found = 0
    deadline = time.monotonic() + 20
    while not found and time.monotonic() < deadline:
        browser.drain(0.2)
        found = browser.evaluate(session, "document.querySelectorAll('#search-results li').length")
    assert found > 0
    assert page_errors(browser.events) == []


def test_devtools_reports_page_errors(browser: DevTools, tmp_path: Path) -> None:
    """The check above can fail: a page with an exception, a console.error and a missing
    image yields all three."""
    page = tmp_path / "broken.html"
    page.write_text(
        '<html><body><img src="missing.png"><script>console.error("boom");'
        "undefinedFunction();</script></body></html>"
    )
    session = browser.open_tab()
    browser.events.clear()
    browser.call("Page.navigate", session, url=page.as_uri())
    browser.wait_for("Page.loadEventFired", timeout=60)
    browser.drain(0.3)
    errors = page_errors(browser.events)
    assert any("boom" in e for e in errors)
    assert any("undefinedFunction" in e for e in errors)
    assert any("missing.png" in e for e in errors)
