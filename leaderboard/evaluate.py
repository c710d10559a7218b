"""Evaluate agents on tracks and build the leaderboard (``acnomdp-leaderboard``).

Examples::

    # the shipped reference agents on the default track: replays the published episodes
    # (their recorded seeds), checks every one, prints the leaderboard
    acnomdp-leaderboard reference

    # your agent, sandboxed, on one track (results under ./runs/leaderboard/)
    acnomdp-leaderboard run --agent leaderboard/examples/lean_agent.py:LeanAgent --entry my-agent \\
        --track cartpole-paper

    # rebuild LEADERBOARD.md and the page (site/index.html) from result files
    acnomdp-leaderboard build --results-dir runs/leaderboard/results

    # maintainers: a fresh secret key for a new evaluation season
    acnomdp-leaderboard new-key ~/keys/season-2.key
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import difflib
import importlib.util
import json
import os
import queue
import signal
import sys
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from importlib import resources
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from leaderboard.names import check_name
from leaderboard.report import html_page, load_track_results, markdown
from leaderboard.results import PUBLISHED_RESULTS_DIR, ResultFileError, read_results
from leaderboard.runner import (
    Job,
    JobReport,
    SeedPlan,
    SpentKeyError,
    check_key_unpublished,
    result_path,
    run_job,
)
from leaderboard.seeds import fingerprint, new_key_file, read_key
from leaderboard.tracks import DEFAULT_TRACK, Track, available_tracks, load_track

HERE = Path(__file__).resolve().parent
RESULTS_DIR = PUBLISHED_RESULTS_DIR  # the published results
ENTRIES_FILE = HERE / "reference_entries.json"
COMPARED_FIELDS = (
    "extrinsic_return",
    "costed_return",
    "measurements",
    "env_steps",
    "status",
    "reset_seed",
    "agent_seed",
    "sensor_readings",  # tracks with sensors (absent from both files otherwise)
    "sensor_price_paid",
)


def scratch_dir() -> Path:
    """Where commands write by default: ``./runs/leaderboard``."""
    return Path.cwd() / "runs" / "leaderboard"


def shipped_file(name: str) -> str:
    """The installed path of a file the package ships, named ``package/relative/path``
    (``baselines/results/CartPole/dmsoa/seed0/best.pt``): found through
    ``importlib.resources``, so it works from a checkout and from an installed wheel."""
    package, _, relative = name.partition("/")
    path = Path(str(resources.files(package).joinpath(relative)))
    if not path.is_file():
        raise FileNotFoundError(f"{name} is not installed with package {package!r} ({path})")
    return str(path)


def reference_entries() -> list[dict[str, Any]]:
    """The shipped reference entries (``reference_entries.json``)."""
    entries: list[dict[str, Any]] = json.loads(ENTRIES_FILE.read_text())
    return entries


def reference_jobs(
    track: Track,
    seeds: str = "replay",
    key_file: str | None = None,
    only: Sequence[str] | None = None,
) -> list[Job]:
    """The shipped reference entries that apply to ``track``.

    ``seeds="replay"`` replays the published episodes of each entry (their recorded
    seeds); an entry with no published file is evaluated on fresh secret seeds.
    """
    jobs = []
    for e in reference_entries():
        if track.name not in e.get("tracks", [track.name]):
            continue
        if only is not None and e["entry"] not in only:
            continue
        weights = shipped_file(e["weights"]) if e.get("weights") else None
        published = result_path(RESULTS_DIR, track, e["entry"])
        if seeds == "replay" and published.is_file():
            plan = SeedPlan("replay", replay_file=str(published))
        else:
            plan = SeedPlan("secret", key_file=key_file)
        jobs.append(
            Job(
                entry=e["entry"],
                method=e.get("method"),
                run=e.get("run", "0"),
                agent=e["agent"],
                interface=e.get("interface", "measure"),
                action_encoding=e.get("action_encoding", "flat"),
                weights=weights,
                agent_kwargs=e.get("agent_kwargs", {}),
                seeds=plan,
            )
        )
    return jobs


class _Progress:
    """A tqdm bar when tqdm is installed, else one line per finished job."""

    def __init__(self, total: int, description: str) -> None:
        try:
            from tqdm import tqdm  # type: ignore[import-untyped,unused-ignore]

            self._bar: Any = tqdm(total=total, desc=description, unit="episode")
        except ImportError:
            self._bar = None
            print(f"{description}: {total} episodes", file=sys.stderr)

    def update(self, n: int) -> None:
        if self._bar is not None:
            self._bar.update(n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


_PROGRESS: Any = None


def _worker_init(progress: Any) -> None:
    """Pool workers die with the main process (no orphan keeps appending)."""
    global _PROGRESS
    _PROGRESS = progress
    if sys.platform == "linux":
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def _run_in_worker(job: Job, track: Track, results_dir: Path) -> JobReport:
    return run_job(job, track, results_dir, progress=_PROGRESS.put)


def run_jobs(
    jobs: Sequence[tuple[Job, Track]],
    results_dir: Path,
    workers: int = 2,
    executor: str = "local",
) -> tuple[list[JobReport], list[str]]:
    """Run ``jobs`` in parallel with a progress bar over episodes; return reports, errors."""
    total = sum(len(track.episodes()) for _, track in jobs)
    bar = _Progress(total, f"evaluating {len(jobs)} entries")
    if executor == "ray":
        return _run_ray(jobs, results_dir, bar)
    ctx = get_context("spawn")
    progress = ctx.Queue()
    reports: list[JobReport] = []
    errors: list[str] = []
    with ProcessPoolExecutor(
        max_workers=max(1, workers), mp_context=ctx, initializer=_worker_init, initargs=(progress,)
    ) as pool:
        futures: dict[Future[JobReport], tuple[Job, Track]] = {
            pool.submit(_run_in_worker, job, track, results_dir): (job, track)
            for job, track in jobs
        }
        pending = set(futures)
        while pending:
            with contextlib.suppress(queue.Empty):
                bar.update(progress.get(timeout=0.2))
            for fut in [f for f in pending if f.done()]:
                pending.discard(fut)
                job, track = futures[fut]
                error = fut.exception()
                if error is not None:
                    errors.append(f"{job.entry} on {track.name}: {error}")
                else:
                    reports.append(fut.result())
        while True:
            try:
                bar.update(progress.get(timeout=0.05))
            except queue.Empty:
                break
    bar.close()
    return reports, errors


def _run_ray(
    jobs: Sequence[tuple[Job, Track]], results_dir: Path, bar: _Progress
) -> tuple[list[JobReport], list[str]]:
    try:
        import ray  # type: ignore[import-not-found,unused-ignore]
    except ImportError:
        raise SystemExit("--executor ray needs ray: pip install 'acnomdp-envs[ray]'") from None
    if not ray.is_initialized():
        ray.init(address="auto" if _ray_address_known() else None, include_dashboard=False)
    remote = ray.remote(run_job)
    refs = {remote.remote(job, track, results_dir): (job, track) for job, track in jobs}
    reports, errors = [], []
    for ref, (job, track) in refs.items():
        try:
            reports.append(ray.get(ref))
        except Exception as e:
            errors.append(f"{job.entry} on {track.name}: {e}")
        bar.update(len(track.episodes()))
    bar.close()
    return reports, errors


def _ray_address_known() -> bool:
    import os

    return bool(os.environ.get("RAY_ADDRESS"))


def _no_symlinks(*paths: Path) -> None:
    for path in paths:
        if path.is_symlink():
            raise ValueError(f"refusing to write through a symlink: {path} -> {os.readlink(path)}")


def _write_text(path: Path, text: str) -> None:
    """Write ``path`` (never through a symlink planted there)."""
    _no_symlinks(path)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o644)
    with open(fd, "w", encoding="utf-8") as fh:
        fh.write(text)


def build(
    tracks: list[Track], results_dir: Path, out_dir: Path, site_dir: Path | None = None
) -> str:
    """Write LEADERBOARD.md into ``out_dir`` and the page ``index.html`` into ``site_dir``
    (default ``out_dir/site``) for ``tracks``; return the Markdown.

    Refuses (``ValueError``) a results directory that does not exist and a symlink where
    it writes (the out-dir, the site dir and the two files)."""
    if not Path(results_dir).is_dir():
        raise ValueError(f"--results-dir: no such directory: {results_dir}")
    site_dir = out_dir / "site" if site_dir is None else site_dir
    _no_symlinks(out_dir, site_dir)
    loaded = [(t, *load_track_results(t, results_dir)) for t in tracks]
    text = markdown(loaded)
    out_dir.mkdir(parents=True, exist_ok=True)
    _write_text(out_dir / "LEADERBOARD.md", text + "\n")
    site_dir.mkdir(parents=True, exist_ok=True)
    _write_text(site_dir / "index.html", html_page(loaded))
    return text


def installed_package_problem() -> str | None:
    """Why ``--publish`` may not write into the package here (``None``: a checkout)."""
    if any(part in ("site-packages", "dist-packages") for part in HERE.parts):
        return (
            f"--publish writes the package's tracked files, but leaderboard is installed at "
            f"{HERE} (not a checkout); run it from a git checkout installed with "
            "`pip install -e .`"
        )
    return None


def _baselines_missing() -> str | None:
    """The first package the trained reference entries need that is not installed."""
    for name in ("torch",):
        if importlib.util.find_spec(name) is None:
            return name
    return None


def compare_with_published(tracks: list[Track], results_dir: Path) -> tuple[str, bool]:
    """How many freshly evaluated episodes equal the published ones, field by field."""
    same = total = 0
    differing: list[str] = []
    for track in tracks:
        for path in sorted((results_dir / track.name).glob("*.jsonl")):
            published = RESULTS_DIR / track.name / path.name
            if not published.is_file() or published.resolve() == path.resolve():
                continue
            try:
                ours = {(r["seed"], r["episode"]): r for r in read_results(path, track).episodes}
                theirs = {
                    (r["seed"], r["episode"]): r for r in read_results(published, track).episodes
                }
            except ResultFileError as e:
                differing.append(str(e))
                continue
            for key, record in theirs.items():
                total += 1
                mine = ours.get(key)
                if mine is not None and all(mine.get(f) == record.get(f) for f in COMPARED_FIELDS):
                    same += 1
                else:
                    differing.append(f"{track.name}/{path.stem} {key}")
    if total == 0:
        return "no published results to compare with", False
    lines = [f"reproduced: {same}/{total} episodes identical to the published results"]
    lines += [f"  differs: {d}" for d in differing[:10]]
    return "\n".join(lines), same == total and not differing


def _clear_scratch(jobs: Sequence[tuple[Job, Track]], results_dir: Path) -> None:
    """Remove earlier reproductions of these jobs from the default scratch dir (files of
    an older protocol could not be resumed, and a reproduction replays every episode)."""
    for job, track in jobs:
        path = result_path(results_dir, track, job.entry)
        for stale in (path, path.with_suffix(".jsonl.lock"), path.with_suffix(".log")):
            stale.unlink(missing_ok=True)


def _tracks(name: str) -> list[Track]:
    if name == "all":
        return [load_track(n) for n in available_tracks()]
    if name not in available_tracks():
        if name.endswith(".json") or os.sep in name:
            if not Path(name).is_file():
                raise ValueError(f"no such file: {name}")
        else:
            close = difflib.get_close_matches(name, available_tracks(), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(
                f"unknown track {name!r}{hint} (tracks: {', '.join(available_tracks())}, "
                "all, or a track file)"
            )
    return [load_track(name)]


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Appends an option's default once, where its help does not already say it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (
            "default" in text
            or not action.option_strings
            or action.default in (None, False, argparse.SUPPRESS)
        ):
            return text
        return text + " (default: %(default)s)"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="acnomdp-leaderboard",
        description=(__doc__ or "").split("\n")[0],
        allow_abbrev=False,
        formatter_class=_Formatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    common.add_argument(
        "--track", default=DEFAULT_TRACK, help=f"a track name {available_tracks()}, a file, or all"
    )
    common.add_argument(
        "--results-dir",
        type=Path,
        default=None,
        help="result files (default: run: ./runs/leaderboard/results; reference: "
        "./runs/leaderboard/reference; build: the published results)",
    )
    common.add_argument(
        "--out-dir",
        type=Path,
        default=None,
        help="where LEADERBOARD.md and site/ go (default: next to the results under ./runs)",
    )
    common.add_argument("--workers", type=int, default=2, help="parallel jobs (processes)")
    common.add_argument("--executor", choices=("local", "ray"), default="local", help="where")
    evaluation = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    evaluation.add_argument(
        "--no-sandbox",
        action="store_true",
        help="run agents without the bubblewrap sandbox (results are marked unofficial)",
    )
    evaluation.add_argument(
        "--retry-interrupted",
        action="store_true",
        help="replay episodes that started and never finished (default: they count as failed)",
    )
    formatter = _Formatter
    ref = sub.add_parser(
        "reference",
        parents=[common, evaluation],
        help="evaluate the shipped agents and check them against the published results",
        formatter_class=formatter,
        allow_abbrev=False,
    )
    ref.add_argument("--only", nargs="*", default=None, help="entries to evaluate (default: all)")
    ref.add_argument(
        "--publish",
        action="store_true",
        help="maintainers: evaluate on fresh secret seeds from --seed-key into the package's "
        "published results and rebuild its LEADERBOARD.md (the page goes under ./runs)",
    )
    ref.add_argument("--seed-key", default=None, help="secret key file (hex) for --publish")
    run = sub.add_parser(
        "run",
        parents=[common, evaluation],
        help="evaluate one agent",
        formatter_class=formatter,
        allow_abbrev=False,
    )
    run.add_argument("--agent", required=True, help="package.module:Class or file.py:Class")
    run.add_argument("--entry", required=True, help="the leaderboard name of this entry")
    run.add_argument(
        "--method",
        default=None,
        help="the method this entry is one run of: the board ranks methods over their runs "
        "(default: the entry name)",
    )
    run.add_argument("--run-id", default="0", help="the run id within the method (e.g. a seed)")
    run.add_argument(
        "--interface",
        choices=("measure", "macro"),
        default=None,
        help="the interface it plays (default: what the agent class declares)",
    )
    run.add_argument(
        "--action-encoding",
        choices=("flat", "tuple"),
        default=None,
        help="(default: what the agent class declares)",
    )
    run.add_argument("--weights", default=None, help="a weights file for the agent's load()")
    run.add_argument("--agent-kwargs", default="{}", help="constructor kwargs, a JSON object")
    seeds = run.add_mutually_exclusive_group()
    seeds.add_argument(
        "--seed-key",
        default=None,
        help="secret key file (hex) the reset seeds are drawn from (default: a fresh key "
        "per result file, kept beside it)",
    )
    seeds.add_argument(
        "--public-seeds",
        action="store_true",
        help="development: the public seed schedule an agent could predict (labelled on the board)",
    )
    key = sub.add_parser(
        "new-key",
        help="maintainers: make a fresh secret seed key for a new season (owner-only file)",
        formatter_class=formatter,
        allow_abbrev=False,
    )
    key.add_argument("file", type=Path, help="the key file to create (must not exist)")
    bld = sub.add_parser(
        "build",
        parents=[common],
        help="rebuild the leaderboard from result files",
        formatter_class=formatter,
        allow_abbrev=False,
    )
    bld.add_argument(
        "--publish",
        action="store_true",
        help="maintainers: write the package's tracked LEADERBOARD.md (the page goes to "
        "./runs/leaderboard/published/site)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command == "new-key":
        if args.file.exists() or args.file.is_symlink():
            parser.error(f"{args.file} exists; a key file is never overwritten")
        made = new_key_file(args.file)
        print(f"new seed key {fingerprint(made)} in {args.file} (owner-only; keep it secret)")
        return 0
    if args.workers < 1:
        parser.error(f"--workers must be >= 1; got {args.workers}")
    try:
        tracks = _tracks(args.track)
    except ValueError as e:
        parser.error(f"--track: {e}")
    publish = getattr(args, "publish", False)
    if args.results_dir is None:
        args.results_dir = {
            "run": scratch_dir() / "results",
            "reference": RESULTS_DIR if publish else scratch_dir() / "reference",
            "build": RESULTS_DIR,
        }[args.command]
    if args.out_dir is None:
        if publish:
            args.out_dir = HERE
        elif args.command == "build":
            published = args.results_dir.resolve() == RESULTS_DIR.resolve()
            args.out_dir = scratch_dir() / "published" if published else scratch_dir()
        else:
            args.out_dir = args.results_dir if args.command == "reference" else scratch_dir()
    if publish and installed_package_problem():
        parser.error(str(installed_package_problem()))
    if args.command == "build" and not args.results_dir.is_dir():
        parser.error(f"--results-dir: no such directory: {args.results_dir}")
    if args.command == "reference" and _baselines_missing():
        print(
            f"error: the reference entries need {_baselines_missing()}: "
            "pip install 'acnomdp-envs[baselines]'",
            file=sys.stderr,
        )
        return 2
    if getattr(args, "seed_key", None):
        try:
            check_key_unpublished(read_key(args.seed_key))
        except SpentKeyError as e:
            parser.error(f"--seed-key: {e}")
        except (OSError, ValueError) as e:
            parser.error(f"--seed-key: {e}")
    jobs: list[tuple[Job, Track]] = []
    sandbox = not getattr(args, "no_sandbox", False)
    retry = getattr(args, "retry_interrupted", False)
    try:
        if args.command == "reference":
            if publish and not args.seed_key:
                parser.error("reference --publish needs --seed-key (a secret key file)")
            known = {e["entry"] for e in reference_entries()}
            unknown = sorted(set(args.only or []) - known)
            if unknown:
                parser.error(f"--only: unknown entries {unknown}; known: {sorted(known)}")
            mode = "secret" if publish else "replay"
            for track in tracks:
                for job in reference_jobs(track, mode, args.seed_key, args.only):
                    if args.only is None or job.entry in args.only:
                        job = Job(
                            **{**job.__dict__, "sandbox": sandbox, "retry_interrupted": retry}
                        )
                        jobs.append((job, track))
        elif args.command == "run":
            try:
                kwargs = json.loads(args.agent_kwargs)
            except json.JSONDecodeError as e:
                parser.error(f"--agent-kwargs must be a JSON object: {e}")
            if not isinstance(kwargs, dict):
                parser.error("--agent-kwargs must be a JSON object")
            if args.seed_key:
                plan = SeedPlan("secret", key_file=args.seed_key)
            else:
                plan = SeedPlan("public" if args.public_seeds else "secret")
            job = Job(
                check_name(args.entry, "--entry"),
                args.agent,
                args.interface,
                args.action_encoding,
                args.weights,
                kwargs,
                sandbox=sandbox,
                seeds=plan,
                retry_interrupted=retry,
                method=args.method,
                run=args.run_id,
            )
            jobs = [(job, t) for t in tracks]
    except ValueError as e:
        parser.error(str(e))
    if (
        args.command == "reference"
        and not publish
        and args.results_dir == scratch_dir() / "reference"
    ):
        _clear_scratch(jobs, args.results_dir)  # a reproduction starts afresh
    reports, errors = (
        run_jobs(jobs, args.results_dir, args.workers, args.executor) if jobs else ([], [])
    )
    # The published board always holds every track (a partial one would drop the others).
    board_tracks = _tracks("all") if publish else tracks
    # --publish writes the tracked LEADERBOARD.md; the page is generated, never tracked:
    # it goes under ./runs.
    site_dir = scratch_dir() / "published" / "site" if publish else None
    try:
        print(build(board_tracks, args.results_dir, args.out_dir, site_dir))
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    status = 0
    if args.command == "reference" and not publish:
        text, ok = compare_with_published(tracks, args.results_dir)
        print(text)
        status |= 0 if ok else 1
    for report in reports:
        if report.already_complete:
            print(f"{report.path}: already complete (nothing to play)", file=sys.stderr)
    failed = [r for r in reports if r.failed]
    for report in failed:
        print(f"error: {report.path.name}: {report.failed} failed episode(s)", file=sys.stderr)
    for error in errors:
        print(f"error: {error}", file=sys.stderr)
    return 1 if errors or failed or status else 0


if __name__ == "__main__":
    raise SystemExit(main())
