"""The test lanes: which long end-to-end tests carry the ``integration`` marker.

The default ``pytest`` leaves them out (``-m 'not slow and not integration'`` in
pyproject.toml); ``pytest -m integration`` runs them, and ``.ci/run`` runs both lanes.
Tests in this directory may also be marked where they are defined
(``@pytest.mark.integration``); the ones below are marked here, by name, so that the
files that define them need not change. A name listed here that its file no longer
defines fails the collection, so a renamed test cannot drift back into the default lane.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.devtools import DevTools, find_chromium

#: ``file::test`` names (without parameters) of the long integration tests.
INTEGRATION = {
    # a seed sweep on a local Ray instance against the process pool (~30 s)
    "tests/test_baselines.py::test_seed_sweep_on_ray_equals_the_local_sweep",
    # the leaderboard's Ray executor against the local pool
    "tests/test_leaderboard.py::test_ray_executor_runs_the_same_jobs",
    # Pong replays: 2 x 700 recorded Pong env steps through both replay layouts (~35 s)
    "tests/test_replay.py::test_pong_batches_equal_the_stacked_layout",
    # short training runs end to end (~10-20 s each; the units they combine stay in the
    # default lane)
    "tests/test_baselines.py::test_validation_keeps_the_best_weights_and_leaves_training_alone",
    "tests/test_baselines.py::test_plots_draw_curves_and_raster",
    "tests/test_baselines.py::test_tiny_training_beats_random_on_trivial_env",
}


@pytest.hookimpl(tryfirst=True)  # before ``-m`` deselects
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    modules: dict[str, object] = {}
    for item in items:
        path = item.nodeid.split("::", 1)[0]
        module = getattr(item, "module", None)
        if module is not None:
            modules[path] = module
        if f"{path}::{getattr(item, 'originalname', item.name)}" in INTEGRATION:
            item.add_marker(pytest.mark.integration)
    missing = sorted(
        name
        for name in INTEGRATION
        if (path := name.split("::", 1)[0]) in modules
        and not hasattr(modules[path], name.split("::", 1)[1])
    )
    if missing:
        raise pytest.UsageError(f"tests/conftest.py INTEGRATION names unknown tests: {missing}")


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[DevTools]:
    """Debian's headless chromium, driven over the DevTools protocol (the page tests of
    test_docs.py and test_leaderboard_site.py); skips where it is not installed."""
    chromium = find_chromium()
    if chromium is None:
        pytest.skip("Debian chromium is not installed (.ci/run installs it)")
    tools = DevTools(chromium, tmp_path_factory.mktemp("chromium-profile"))
    try:
        yield tools
    finally:
        tools.close()
