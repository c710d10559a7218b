"""Sphinx configuration of the acnomdp-envs site (furo theme, MyST Markdown).

Build: ``sphinx-build -W --keep-going -b html docs runs/docs-html``. The environment
pages, the API reference and the track table are generated at build time by
``_ext/acnomdp_docs.py`` (their sources go under the build's doctree directory).
"""

from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))
sys.path.insert(0, str(DOCS.parent))

import acnomdp_envs  # noqa: E402

project = "acnomdp-envs"
author = "acnomdp-envs developers"
copyright = "acnomdp-envs developers"
release = acnomdp_envs.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "acnomdp_docs",
]
source_suffix = {".md": "markdown"}
root_doc = "index"
# ENVIRONMENTS.md is the GitHub-readable table (scripts/ids_table.py); the site builds
# its own pages from the registry. Files of other tools live beside the docs sources.
exclude_patterns = ["ENVIRONMENTS.md", "_ext", "**/README.md"]
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3
# LEADERBOARD.md (included in the leaderboard page) starts its sections at ###.
suppress_warnings = ["myst.header"]

autodoc_default_options = {"member-order": "bysource"}
# API objects stay out of the table of contents (the module sections are in it): with
# them every page's navigation copies every object, and the build takes ~1.5x as long.
toc_object_entries = False
autodoc_typehints = "description"
autodoc_class_signature = "separated"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
html_theme = "furo"
html_title = f"acnomdp-envs {release}"
html_static_path = ["_static"]
# three env steps, the last one measured (the raster colours of the timeline figure)
html_favicon = "_static/favicon.svg"
html_theme_options = {
    "source_repository": "",
    "navigation_with_keys": True,
}
html_show_sourcelink = False
