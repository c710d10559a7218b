"""Evaluate agents on tracks and build the leaderboard (``acnomdp-leaderboard``).

Examples::

    # the shipped reference agents on the default track, then print the leaderboard
    python -m leaderboard.evaluate reference

    # your agent, on one track or all of them
    python -m leaderboard.evaluate run --agent examples/my_agent.py:MyAgent \\
        --entry my-agent --interface measure --track cartpole-paper

    # rebuild LEADERBOARD.md and site/index.html from the result files
    python -m leaderboard.evaluate build
"""

from __future__ import annotations

import argparse
import contextlib
import json
import queue
import sys
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from leaderboard.report import html_page, load_track_results, markdown
from leaderboard.results import ResultFileError, read_results
from leaderboard.runner import Job, run_job
from leaderboard.tracks import DEFAULT_TRACK, Track, available_tracks, load_track

HERE = Path(__file__).resolve().parent
RESULTS_DIR = HERE / "results"  # the published results
SCRATCH_DIR = Path.cwd() / "runs" / "leaderboard"  # where `reference` re-evaluates
ENTRIES_FILE = HERE / "reference_entries.json"
COMPARED_FIELDS = ("extrinsic_return", "costed_return", "measurements", "env_steps", "status")


def reference_jobs(track: Track) -> list[Job]:
    """The shipped reference entries that apply to ``track``."""
    entries = json.loads(ENTRIES_FILE.read_text())
    jobs = []
    for e in entries:
        if track.name not in e.get("tracks", [track.name]):
            continue
        weights = e.get("weights")
        jobs.append(
            Job(
                entry=e["entry"],
                agent=e["agent"],
                interface=e.get("interface", "measure"),
                action_encoding=e.get("action_encoding", "flat"),
                weights=str(HERE.parent / weights) if weights else None,
                agent_kwargs=e.get("agent_kwargs", {}),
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


def _run_job_with_queue(job: Job, track: Track, results_dir: Path, progress: Any) -> str:
    return str(run_job(job, track, results_dir, progress=progress.put))


def run_jobs(
    jobs: Sequence[tuple[Job, Track]],
    results_dir: Path,
    workers: int = 2,
    executor: str = "local",
) -> list[str]:
    """Run ``jobs`` (in parallel), with a progress bar over episodes; return errors."""
    total = sum(len(track.episodes()) for _, track in jobs)
    bar = _Progress(total, f"evaluating {len(jobs)} entries")
    errors: list[str] = []
    if executor == "ray":
        return _run_ray(jobs, results_dir, bar)
    ctx = get_context("spawn")
    with ctx.Manager() as manager:
        progress = manager.Queue()
        with ProcessPoolExecutor(max_workers=max(1, workers), mp_context=ctx) as pool:
            futures: dict[Future[str], Job] = {
                pool.submit(_run_job_with_queue, job, track, results_dir, progress): job
                for job, track in jobs
            }
            pending = set(futures)
            while pending:
                with contextlib.suppress(queue.Empty):
                    bar.update(progress.get(timeout=0.2))
                for fut in [f for f in pending if f.done()]:
                    pending.discard(fut)
                    if fut.exception() is not None:
                        errors.append(f"{futures[fut].entry}: {fut.exception()}")
            while not progress.empty():
                bar.update(progress.get())
    bar.close()
    return errors


def _run_ray(jobs: Sequence[tuple[Job, Track]], results_dir: Path, bar: _Progress) -> list[str]:
    try:
        import ray  # type: ignore[import-not-found,unused-ignore]
    except ImportError:
        raise SystemExit("--executor ray needs ray: pip install 'acnomdp-envs[ray]'") from None
    if not ray.is_initialized():
        ray.init(address="auto" if _ray_address_known() else None, include_dashboard=False)
    remote = ray.remote(run_job)
    refs = {remote.remote(job, track, results_dir): (job, track) for job, track in jobs}
    errors = []
    for ref, (job, track) in refs.items():
        try:
            ray.get(ref)
        except Exception as e:
            errors.append(f"{job.entry}: {e}")
        bar.update(len(track.episodes()))
    bar.close()
    return errors


def _ray_address_known() -> bool:
    import os

    return bool(os.environ.get("RAY_ADDRESS"))


def build(tracks: list[Track], results_dir: Path, out_dir: Path) -> str:
    """Write LEADERBOARD.md and site/index.html for ``tracks``; return the Markdown."""
    loaded = [(t, *load_track_results(t, results_dir)) for t in tracks]
    text = markdown(loaded)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "LEADERBOARD.md").write_text(text + "\n")
    (out_dir / "site").mkdir(exist_ok=True)
    (out_dir / "site" / "index.html").write_text(html_page(loaded))
    return text


def compare_with_published(tracks: list[Track], results_dir: Path) -> str:
    """How many freshly evaluated episodes equal the published ones, field by field."""
    same = total = 0
    differing: list[str] = []
    for track in tracks:
        for path in sorted((results_dir / track.name).glob("*.jsonl")):
            published = RESULTS_DIR / track.name / path.name
            if not published.is_file() or published.resolve() == path.resolve():
                continue
            try:
                ours = {(r["seed"], r["episode"]): r for r in read_results(path).episodes}
                theirs = {(r["seed"], r["episode"]): r for r in read_results(published).episodes}
            except ResultFileError as e:
                differing.append(str(e))
                continue
            for key, record in ours.items():
                if key in theirs:
                    total += 1
                    if all(record[f] == theirs[key][f] for f in COMPARED_FIELDS):
                        same += 1
                    else:
                        differing.append(f"{track.name}/{path.stem} {key}")
    if total == 0:
        return "no published results to compare with"
    lines = [f"reproduced: {same}/{total} episodes identical to {RESULTS_DIR}"]
    lines += [f"  differs: {d}" for d in differing[:10]]
    return "\n".join(lines)


def _tracks(name: str) -> list[Track]:
    return [load_track(n) for n in available_tracks()] if name == "all" else [load_track(name)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="acnomdp-leaderboard", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--track", default=DEFAULT_TRACK, help=f"{available_tracks()} or all")
    common.add_argument(
        "--results-dir",
        type=Path,
        default=None,
        help=f"result files (default: {RESULTS_DIR}; for `reference`: ./runs/leaderboard)",
    )
    common.add_argument(
        "--out-dir",
        type=Path,
        default=None,
        help="where LEADERBOARD.md and site/ go (default: next to the results)",
    )
    common.add_argument("--workers", type=int, default=2, help="local processes")
    common.add_argument("--executor", choices=("local", "ray"), default="local")
    ref = sub.add_parser("reference", parents=[common], help="evaluate the shipped agents")
    ref.add_argument("--only", nargs="*", help="entries to evaluate (default: all)")
    run = sub.add_parser("run", parents=[common], help="evaluate one agent")
    run.add_argument("--agent", required=True, help="package.module:Class or file.py:Class")
    run.add_argument("--entry", required=True, help="the leaderboard name of this entry")
    run.add_argument("--interface", choices=("measure", "macro"), default="measure")
    run.add_argument("--action-encoding", choices=("flat", "tuple"), default="flat")
    run.add_argument("--weights", default=None)
    run.add_argument("--agent-kwargs", default="{}", help="JSON object")
    sub.add_parser("build", parents=[common], help="rebuild the leaderboard from results")
    args = parser.parse_args(argv)

    try:
        tracks = _tracks(args.track)
    except ValueError as e:
        parser.error(str(e))
    if args.results_dir is None:
        args.results_dir = SCRATCH_DIR if args.command == "reference" else RESULTS_DIR
    if args.out_dir is None:
        args.out_dir = HERE if args.results_dir.resolve() == RESULTS_DIR else args.results_dir
    jobs: list[tuple[Job, Track]] = []
    if args.command == "reference":
        for track in tracks:
            jobs += [
                (j, track) for j in reference_jobs(track) if not args.only or j.entry in args.only
            ]
    elif args.command == "run":
        try:
            kwargs = json.loads(args.agent_kwargs)
        except json.JSONDecodeError as e:
            parser.error(f"--agent-kwargs must be a JSON object: {e}")
        job = Job(
            args.entry, args.agent, args.interface, args.action_encoding, args.weights, kwargs
        )
        jobs = [(job, t) for t in tracks if job.interface in t.interfaces]
    errors = run_jobs(jobs, args.results_dir, args.workers, args.executor) if jobs else []
    print(build(tracks, args.results_dir, args.out_dir))
    if args.command == "reference":
        print(compare_with_published(tracks, args.results_dir))
    for error in errors:
        print(f"error: {error}", file=sys.stderr)
    return 1 if errors else 0


if __name__ == "__main__":
    raise SystemExit(main())
