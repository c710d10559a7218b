"""Sphinx extension for the acnomdp-envs site: pages generated from the code at build time.

* One page per registered ``ACNOMDP-*`` id, from the Gymnasium registry spec and
  :data:`acnomdp_envs.TASKS` (no env is made for the 104 ALE games; the few classic
  tasks are made once per interface to show their spaces), an environments index, the
  API reference pages (one per package, every submodule found at build time), the
  leaderboard's track table and a notes page whose toctree holds every other
  top-level ``docs/*.md``. Their sources are written under the build's doctree
  directory, never into the source tree, and registered with Sphinx's project.
* ``{acnomdp-timeline}``: an inline SVG of a measure-interface and a macro-interface
  rollout, drawn from a real run of ``ACNOMDP-CartPole-v0`` (rewards from ``info``).
* The leaderboard's static page is built from the published results into the HTML
  output as ``leaderboard-site/index.html``.
"""

from __future__ import annotations

import html
import importlib
import importlib.util
import json
import pkgutil
import sys
from pathlib import Path
from typing import Any

from docutils import nodes
from docutils.parsers.rst import Directive
from sphinx.application import Sphinx
from sphinx.environment import BuildEnvironment

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

#: Packages whose public API (``__all__``) is documented on one page each.
PUBLIC_API = ("acnomdp_envs", "acnomdp_envs.vector", "acnomdp_envs.multiagent")
#: Packages documented module by module (every non-private submodule).
MODULE_API = ("leaderboard", "baselines")
#: Modules of ``acnomdp_envs`` outside its ``__all__`` that users call directly.
EXTRA_MODULES = (
    "acnomdp_envs.rules.payment",
    "acnomdp_envs.rules.stale",
    "acnomdp_envs.rules.measurement",
    "acnomdp_envs.rules.sensors",
    "acnomdp_envs.layer",
    "acnomdp_envs.demo",
)

#: (title, which tasks, whether their pages join the navigation). The ALE games' pages
#: are orphans reached from their table: 104 more entries in the sidebar of every page
#: would make the navigation unreadable and the build several times slower.
GROUPS = (
    ("Core: classic control and more (no extra needed)", lambda t: t.extra is None, True),
    ("Box2D", lambda t: t.extra == "box2d", True),
    ("Atari (ALE)", lambda t: t.extra == "atari", False),
)


# --- generated pages -------------------------------------------------------------------


def _code(value: Any) -> str:
    return f"`{value!r}`"


def _space(space: Any) -> str:
    """A short form of a space: a Box by its shape and dtype, others as they print."""
    from gymnasium import spaces

    if isinstance(space, spaces.Box):
        return f"Box(shape={space.shape}, dtype={space.dtype})"
    return str(space)


def _extra_installed(extra: str | None) -> bool:
    """Whether the base env of a task that needs ``extra`` can be made here."""
    module = {"box2d": "Box2D", "atari": "ale_py"}.get(extra or "")
    return extra is None or (module is not None and importlib.util.find_spec(module) is not None)


def _install(extra: str | None) -> str:
    return f"`pip install 'acnomdp-envs[{extra}]'`" if extra else "none"


def _spaces(env_id: str) -> list[str]:
    """The action and observation spaces of both interfaces (classic tasks only)."""
    import gymnasium as gym

    lines = ["| interface | action space | observation space |", "|---|---|---|"]
    for interface in ("measure", "macro"):
        env = gym.make(env_id, interface=interface)
        lines.append(
            f"| `{interface}` | `{_space(env.action_space)}` | `{_space(env.observation_space)}` |"
        )
        env.close()
    return lines


def env_page(name: str) -> str:
    """The Markdown page of ``ACNOMDP-<name>-v0``, from its registry spec."""
    import gymnasium as gym
    from ids_table import derived_costs, random_reward

    from acnomdp_envs import TASKS
    from acnomdp_envs.registration import has_batched_implementation

    task = TASKS[name]
    spec = gym.spec(task.env_id)
    derived = derived_costs()
    source = {
        "paper": "given by the paper",
        "derived": "derived by the paper's heuristic (mean per-step extrinsic reward of "
        "seeded random rollouts)",
    }[task.cost_source]
    in_navigation = next(nav for _, keep, nav in GROUPS if keep(task))
    lines = [
        *([] if in_navigation else ["---", "orphan: true", "---", ""]),
        f"# {task.env_id}",
        "",
        f"`{task.env_id}` is the {task.name} task with an observation cost: the base env "
        f"`{task.base_id}` under the AC-NOMDP wrappers (see {{doc}}`the semantics </semantics>`).",
        "",
        "| | |",
        "|---|---|",
        f"| base env | `{task.base_id}` |",
        f"| default cost `c` | {task.cost} ({source}) |",
        f"| random r/step | {random_reward(task.name, derived) or 'not measured'} |",
        f"| time limit | {task.time_limit or 'none: the base env ends the episode'}"
        f"{' env steps' if task.time_limit else ''} |",
        f"| extra to install | {_install(task.extra)} |",
        f"| `gym.make_vec` default | "
        f"{'batched `vector_entry_point`' if has_batched_implementation(task) else 'sync'} |",
        f"| entry point | `{spec.entry_point}` |",
        "",
        "## Registered keyword arguments",
        "",
        "Every one can be overridden in `gym.make(id, **kwargs)` "
        "(see {ref}`the parameters <parameters>`).",
        "",
        "| keyword | default |",
        "|---|---|",
        *(f"| `{k}` | {_code(v)} |" for k, v in spec.kwargs.items() if k != "task"),
        "",
        "## Base env protocol",
        "",
    ]
    if task.base_kwargs:
        lines += [
            "Keyword arguments of the base env, written out so they cannot drift with its "
            "package's defaults (override with `base_kwargs={...}`):",
            "",
            "| keyword | value |",
            "|---|---|",
            *(f"| `{k}` | {_code(v)} |" for k, v in task.base_kwargs.items()),
        ]
    else:
        lines.append(f"The defaults of `{task.base_id}` (override with `base_kwargs={{...}}`).")
    lines += ["", "## Spaces", ""]
    if task.extra != "atari" and _extra_installed(task.extra):
        lines += _spaces(task.env_id)
    elif task.extra == "atari":
        lines.append(
            "`measure`: `Discrete(2n)` over the game's minimal action set of `n` controls, "
            "RGB frames with one extra flag column, `(210, 161, 3)`; `macro`: "
            "`Discrete(3n)`, frames `(210, 160, 3)`."
        )
    else:
        lines.append(
            "`measure`: `Discrete(2n)` and the base observation plus one flag element; "
            "`macro`: `Discrete(3n)` and the base observation (K = 3)."
        )
    lines += [
        "",
        "## Example",
        "",
        "```python",
        "import gymnasium as gym",
        "import acnomdp_envs",
        "",
        f'env = gym.make("{task.env_id}")  # measure interface, default cost {task.cost}',
        "obs, info = env.reset(seed=0)",
        "obs, reward, terminated, truncated, info = env.step(env.action_space.sample())",
        'truth = env.get_wrapper_attr("ground_truth")  # env-side, for evaluation code',
        "```",
        "",
    ]
    return "\n".join(lines)


def environments_index() -> str:
    """The environments index: every id by group, linked to its page, and multi-agent."""
    from ids_table import HEADER, table_rows

    from acnomdp_envs import TASKS

    rows = dict(zip(TASKS, table_rows(link="{{doc}}`{env_id} <{name}>`"), strict=True))
    lines = [
        "# Environments",
        "",
        f"`import acnomdp_envs` registers {len(TASKS)} ids. Every id takes the same "
        "keyword arguments ({ref}`parameters <parameters>`). *random r/step* "
        "is the mean per-step extrinsic reward of seeded random rollouts, the paper's "
        "heuristic from which every cost the paper does not give is taken. This page "
        "and the pages it links are generated from the registry when the site is built.",
        "",
    ]
    for title, keep, in_navigation in GROUPS:
        names = [n for n, t in TASKS.items() if keep(t)]
        lines += [f"## {title}", ""]
        if in_navigation:
            lines += ["```{toctree}", ":hidden:", "", *names, "```", ""]
        lines += [*HEADER, *(rows[n] for n in names), ""]
    lines += ["## Multi-agent (PettingZoo)", ""]
    try:
        from acnomdp_envs.multiagent import TASKS as MA_TASKS
    except ImportError:
        lines.append("Install the `multiagent` extra to list the multi-agent envs here.")
    else:
        lines += [
            "`import acnomdp_envs.multiagent` registers these in PettingZoo's registry "
            "(`pettingzoo.make('parallel', id)` or `'aec'`); see "
            "{mod}`acnomdp_envs.multiagent`.",
            "",
            "| id | base env | default cost | protocol |",
            "|---|---|---|---|",
            *(
                f"| `{t.pettingzoo_id}` | `{t.base_id}` | {t.cost} | {t.note} |"
                for t in MA_TASKS.values()
            ),
        ]
    return "\n".join(lines) + "\n"


def _missing_dependency(module: str) -> str | None:
    """``None`` if ``module`` imports, else the name of the module it lacks."""
    try:
        importlib.import_module(module)
    except ModuleNotFoundError as e:
        return e.name or str(e)
    return None


def _not_built(module: str, missing: str) -> list[str]:
    return [
        f"This build has no `{missing}`, which `{module}` imports: install the extra that "
        "provides it (`pip install -e .[all]` installs every one) to document it here.",
        "",
    ]


def _automodule(module: str, *options: str) -> list[str]:
    return ["```{eval-rst}", f".. automodule:: {module}", *options, "```", ""]


def _submodules(package: str) -> list[str]:
    module = importlib.import_module(package)
    return sorted(
        f"{package}.{info.name}"
        for info in pkgutil.iter_modules(module.__path__)
        if not info.name.startswith("_")
    )


def _already_documented(package: str) -> list[str]:
    """Names in ``package.__all__`` that an earlier public-API page documents already."""
    earlier = [m for m in PUBLIC_API[: PUBLIC_API.index(package)] if not _missing_dependency(m)]
    seen = {
        id(getattr(mod, name))
        for mod in map(importlib.import_module, earlier)
        for name in getattr(mod, "__all__", ())
    }
    module = importlib.import_module(package)
    return [n for n in getattr(module, "__all__", ()) if id(getattr(module, n)) in seen]


def api_page(package: str) -> str:
    """One API page: the package's ``__all__``, or each of its submodules.

    A module whose optional dependency is not installed gets a note instead of its
    reference, so the site builds from the ``docs`` extra alone.
    """
    lines = [f"# `{package}`", ""]
    if missing := _missing_dependency(package):
        return "\n".join(lines + _not_built(package, missing))
    if package in PUBLIC_API:
        options = ["   :members:"]
        if excluded := _already_documented(package):
            options.append(f"   :exclude-members: {', '.join(excluded)}")
        lines += _automodule(package, *options)
        if excluded:
            names = ", ".join(f"`{n}`" for n in excluded)
            lines += [f"Also exported here, documented with `{PUBLIC_API[0]}`: {names}.", ""]
        modules = list(EXTRA_MODULES) if package == "acnomdp_envs" else []
    else:
        lines += _automodule(package)
        modules = _submodules(package)
    for module in modules:
        lines += [f"## `{module}`", ""]
        if missing := _missing_dependency(module):
            lines += _not_built(module, missing)
        else:
            lines += _automodule(module, "   :members:")
    return "\n".join(lines)


def api_index() -> str:
    packages = (*PUBLIC_API, *MODULE_API)
    return "\n".join(
        [
            "# API reference",
            "",
            "Generated from the docstrings when the site is built. The core "
            "(`acnomdp_envs`, `acnomdp_envs.vector`) needs only gymnasium and numpy; "
            "`acnomdp_envs.multiagent` needs the `multiagent` extra, `baselines` the "
            "`baselines` extra (torch).",
            "",
            "```{toctree}",
            ":maxdepth: 1",
            "",
            *packages,
            "```",
            "",
        ]
    )


def tracks_page() -> str:
    """The shipped tracks, read from ``leaderboard/tracks/*.json``."""
    lines = [
        "# Tracks",
        "",
        "The shipped tracks (`leaderboard/tracks/*.json`), read when the site is built.",
        "",
        "| track | env id | env kwargs | interfaces | seeds x episodes | success rule | "
        "description |",
        "|---|---|---|---|---|---|---|",
    ]
    for path in sorted((ROOT / "leaderboard" / "tracks").glob("*.json")):
        track = json.loads(path.read_text())
        seeds = track.get("seeds", [])
        kwargs = ", ".join(f"{k}={v!r}" for k, v in track.get("env_kwargs", {}).items())
        lines.append(
            f"| `{track.get('name', path.stem)}` | `{track.get('env_id', '')}` | "
            f"`{kwargs}` | {', '.join(track.get('interfaces', []))} | "
            f"{len(seeds)} x {track.get('episodes_per_seed', '')} | "
            f"`{track.get('success', '')}` | {track.get('description', '')} |"
        )
    return "\n".join(lines) + "\n"


#: The top-level pages the root toctree names; any other ``docs/*.md`` is a note.
MAIN_PAGES = frozenset(
    {"index", "getting-started", "semantics", "sensors", "pitfalls", "ARCHITECTURE", "citing"}
)


def notes_page(found_docs: set[str]) -> str:
    """A page whose toctree holds every other top-level ``docs/*.md`` (e.g. ``PONG.md``)."""
    notes = sorted(d for d in found_docs if "/" not in d and d not in MAIN_PAGES)
    lines = [
        "# Notes",
        "",
        "Further notes kept beside the documentation sources (`docs/*.md`), on specific "
        "tasks, tracks and runs.",
        "",
    ]
    if notes:
        lines += ["```{toctree}", ":maxdepth: 1", "", *notes, "```", ""]
    else:
        lines += ["There are none in this version.", ""]
    return "\n".join(lines)


def generated_pages(found_docs: set[str]) -> dict[str, str]:
    """Every generated page, by docname."""
    from acnomdp_envs import TASKS

    pages = {"environments/index": environments_index(), "notes": notes_page(found_docs)}
    pages.update({f"environments/{name}": env_page(name) for name in TASKS})
    pages["api/index"] = api_index()
    pages.update({f"api/{package}": api_page(package) for package in (*PUBLIC_API, *MODULE_API)})
    pages["leaderboard/tracks"] = tracks_page()
    return pages


def _register_generated(
    app: Sphinx, env: BuildEnvironment, added: set[str], changed: set[str], removed: set[str]
) -> list[str]:
    """Write the generated sources under the doctree dir and add them to the project."""
    project = env.project
    if not hasattr(project, "_docname_to_path"):
        raise RuntimeError(
            "this Sphinx version's Project has no _docname_to_path; the docs extra pins "
            "a Sphinx whose project can hold generated documents"
        )
    out_dir = Path(app.doctreedir) / "generated-sources"
    pages = generated_pages(set(project.docnames))
    for docname, text in pages.items():
        path = out_dir / f"{docname}.md"
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.is_file() or path.read_text() != text:
            path.write_text(text)
        project.docnames.add(docname)
        project._docname_to_path[docname] = path
        project._path_to_docname[path] = docname
        removed.discard(docname)
    return list(pages)


# --- the timeline figure ---------------------------------------------------------------

MEASURED, UNMEASURED = "#e6862e", "#3b75af"  # the paper's raster colours


def _rollouts() -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """A real measure-interface and macro-interface rollout of ACNOMDP-CartPole-v0."""
    import gymnasium as gym

    import acnomdp_envs  # noqa: F401

    measure_steps = []
    env = gym.make("ACNOMDP-CartPole-v0")
    env.reset(seed=0)
    for t, measure in enumerate((False, False, True, False, True, True)):
        control = t % 2
        _, reward, _, _, info = env.step(control + 2 * int(measure))
        measure_steps.append(
            {"control": control, "measured": info["measured"], "reward": float(reward)}
        )
    env.close()
    macro_steps = []
    env = gym.make("ACNOMDP-CartPole-v0", interface="macro")
    env.reset(seed=0)
    for control, k in ((0, 3), (1, 1), (0, 2)):
        _, reward, _, _, info = env.step(control + 2 * (k - 1))
        macro_steps.append(
            {
                "control": control,
                "k": info["repeat"],
                "step_rewards": [float(r) for r in info["step_rewards"]],
                "reward": float(reward),
            }
        )
    env.close()
    return measure_steps, macro_steps


def timeline_svg() -> str:
    """Two timelines over six env steps: measure interface (top), macro (bottom)."""
    measure_steps, macro_steps = _rollouts()
    cell, left, top = 92, 150, 28
    width = left + cell * 6 + 10
    parts: list[str] = []

    def text(x: float, y: float, s: str, anchor: str = "middle", weight: str = "normal") -> None:
        parts.append(
            f'<text x="{x}" y="{y}" text-anchor="{anchor}" font-weight="{weight}" '
            f'fill="currentColor">{html.escape(s)}</text>'
        )

    def box(x: float, y: float, w: float, h: float, fill: str, label: str = "") -> None:
        parts.append(
            f'<rect x="{x}" y="{y}" width="{w}" height="{h}" rx="4" fill="{fill}" '
            'stroke="currentColor" stroke-opacity="0.35"/>'
        )
        if label:
            parts.append(
                f'<text x="{x + w / 2}" y="{y + h / 2 + 5}" text-anchor="middle" '
                f'fill="#ffffff">{html.escape(label)}</text>'
            )

    y = top
    text(10, y, "measure interface (OSMBOA): one decision per env step", "start", "bold")
    y += 14
    for i in range(6):
        text(left + cell * i + cell / 2, y + 12, f"t={i} -> s({i + 1})")
    rows = ("action (control, m)", "s(t+1) shown?", "reward paid")
    for r, label in enumerate(rows):
        text(left - 10, y + 44 + 34 * r, label, "end")
    for i, step in enumerate(measure_steps):
        x = left + cell * i + 4
        colour = MEASURED if step["measured"] else UNMEASURED
        box(x, y + 24, cell - 8, 28, colour, f"({step['control']}, {int(step['measured'])})")
        box(
            x,
            y + 58,
            cell - 8,
            28,
            colour,
            "fresh" if step["measured"] else "stale (last)",
        )
        text(x + (cell - 8) / 2, y + 112, f"{step['reward']:g}")
    y += 150
    text(10, y, "macro interface (DMSOA): one decision per k env steps", "start", "bold")
    y += 14
    labels = ("decision (control, k)", "s shown?", "step_rewards", "decision reward")
    for r, label in enumerate(labels):
        text(left - 10, y + 30 + 34 * r, label, "end")
    col = 0
    for step in macro_steps:
        k = step["k"]
        x = left + cell * col + 4
        box(x, y + 10, cell * k - 8, 28, "#7a7a7a", f"({step['control']}, {k})")
        for j, r in enumerate(step["step_rewards"]):
            last = j == k - 1
            xj = left + cell * (col + j) + 4
            box(
                xj,
                y + 44,
                cell - 8,
                28,
                MEASURED if last else UNMEASURED,
                "fresh" if last else "never",
            )
            text(xj + (cell - 8) / 2, y + 98, f"{r:g}")
        text(x + (cell * k - 8) / 2, y + 132, f"{step['reward']:g}", weight="bold")
        col += k
    height = y + 168
    legend_y = height - 4
    box(10, legend_y - 14, 14, 14, MEASURED)
    text(30, legend_y - 2, "measured: the true state is shown", "start")
    box(290, legend_y - 14, 14, 14, UNMEASURED)
    text(310, legend_y - 2, "unmeasured: the cost c = 1.1 is paid instead of r_ext", "start")
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {width} {height + 6}" '
        f'width="100%" role="img" font-family="sans-serif" font-size="13" '
        'aria-label="Timelines of the measure and the macro interface on CartPole">'
        "<title>Timelines of the measure and the macro interface on CartPole</title>"
        + "".join(parts)
        + "</svg>"
    )


class TimelineDirective(Directive):
    """``{acnomdp-timeline}``: the inline timeline figure."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        figure = nodes.container(classes=["acnomdp-timeline"])
        figure += nodes.raw("", timeline_svg(), format="html")
        return [figure]


def rules_rst(which: str) -> str:
    """The RST of a rules table, built from the registries (:mod:`acnomdp_envs.rules`).

    ``"payment"``: the payment table and one line per cost model and reward mode;
    ``"sensors"``: the payment table with sensors;
    ``"stale"``: one line per stale fill. A rule added to a registry appears here.
    """
    from acnomdp_envs import rules

    if which == "payment":
        lines = [".. list-table::", "   :header-rows: 1", ""]
        for row in [("one env step", "``bonus``", "``penalty``"), *rules.payment_table()]:
            lines.append(f"   * - {row[0]}")
            lines.extend(f"     - {cell}" for cell in row[1:])
        lines.append("")
        for model in rules.COST_MODELS.values():
            lines.append(f"* ``cost_model={model.name!r}``: {model.summary}")
        for mode in rules.REWARD_MODES.values():
            lines.append(f"* ``reward_mode={mode.name!r}``: {mode.summary}")
        return "\n".join(lines) + "\n"
    if which == "sensors":
        lines = [".. list-table::", "   :header-rows: 1", ""]
        for row in [("one env step", "``bonus``", "``penalty``"), *rules.sensor_payment_table()]:
            lines.append(f"   * - {row[0]}")
            lines.extend(f"     - {cell}" for cell in row[1:])
        return "\n".join(lines) + "\n"
    if which == "stale":
        return "".join(
            f"* ``stale={fill.name!r}``: {fill.summary}\n" for fill in rules.STALE_FILLS.values()
        )
    raise ValueError(f"acnomdp-rules takes 'payment', 'sensors' or 'stale'; got {which!r}")


class RulesDirective(Directive):
    """``{acnomdp-rules} payment`` / ``stale``: a table of the registered rules."""

    required_arguments = 1
    has_content = False

    def run(self) -> list[nodes.Node]:
        from docutils.statemachine import StringList

        container = nodes.container(classes=["acnomdp-rules"])
        text = rules_rst(self.arguments[0])
        self.state.nested_parse(StringList(text.splitlines()), self.content_offset, container)
        return [container]


# --- the leaderboard's static page -----------------------------------------------------


def _build_leaderboard_site(app: Sphinx, exception: Exception | None) -> None:
    """Build the leaderboard's page from the published results into the HTML output
    (``leaderboard-site/index.html``): the page is generated, never tracked."""
    if exception is not None or app.builder.format != "html":
        return
    from leaderboard.report import html_page, load_track_results
    from leaderboard.results import PUBLISHED_RESULTS_DIR
    from leaderboard.tracks import available_tracks, load_track

    tracks = [load_track(name) for name in available_tracks()]
    loaded = [(t, *load_track_results(t, PUBLISHED_RESULTS_DIR)) for t in tracks]
    target = Path(app.outdir) / "leaderboard-site"
    target.mkdir(exist_ok=True)
    (target / "index.html").write_text(html_page(loaded))


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("acnomdp-timeline", TimelineDirective)
    app.add_directive("acnomdp-rules", RulesDirective)
    app.connect("env-get-outdated", _register_generated)
    app.connect("build-finished", _build_leaderboard_site)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
