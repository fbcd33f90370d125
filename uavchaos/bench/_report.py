"""Helpers for writing benchmark reports under ``docs/results/``.

Several suites contribute to one file (``performance.md``): each owns a section delimited
by HTML comments, replaced in place so suites can be rerun independently.
"""

from __future__ import annotations

import platform
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

RESULTS_DIR = Path("docs/results")


def machine_line() -> str:
    import os

    return (
        f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"{datetime.now(UTC).strftime('%Y-%m-%d')}"
    )


def write_section(filename: str, section: str, markdown: str, title: str | None = None) -> Path:
    """Replace (or append) the section ``section`` of ``docs/results/<filename>``."""
    path = RESULTS_DIR / filename
    path.parent.mkdir(parents=True, exist_ok=True)
    begin, end = f"<!-- section:{section} -->", f"<!-- /section:{section} -->"
    block = f"{begin}\n{markdown.rstrip()}\n{end}\n"
    text = path.read_text() if path.exists() else f"# {title or filename}\n\n"
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        text = head + block + tail.lstrip("\n")
    else:
        text = text.rstrip("\n") + "\n\n" + block
    path.write_text(text)
    return path


def md_table(header: list[str], rows: list[list[object]]) -> str:
    """A GitHub-markdown table."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        out.append("| " + " | ".join(str(c) for c in row) + " |")
    return "\n".join(out)


def run_cached(
    jobs: Sequence[Any],
    fn: Callable[[Any], Any],
    key: Callable[[Any], str],
    workers: int,
    cache: Path | None,
    *,
    run: bool = True,
    announce: str = "",
    progress: Callable[[Any, Any], str] | None = None,
) -> dict[str, Any]:
    """Run the ``jobs`` not yet in the pickle ``cache`` (keyed by ``key(job)``) on a pool
    of ``workers`` processes, saving the cache after every result so an interrupted bench
    resumes; ``run=False`` reports from the cache only. Prints ``announce`` (with the
    count) before and ``progress(job, result)`` after each job. Returns every job's result
    that is known, by key, in the jobs' order."""
    import pickle
    from concurrent.futures import ProcessPoolExecutor

    done: dict[str, Any] = {}
    if cache is not None and cache.exists():
        with open(cache, "rb") as fh:
            done = pickle.load(fh)
    todo = [j for j in jobs if key(j) not in done]
    if todo and run:
        if announce:
            print(f"{announce}: {len(todo)} rows to do", flush=True)
        with ProcessPoolExecutor(max_workers=max(1, workers)) as ex:
            for job, res in zip(todo, ex.map(fn, todo), strict=True):
                done[key(job)] = res
                if cache is not None:
                    cache.parent.mkdir(parents=True, exist_ok=True)
                    with open(cache, "wb") as fh:
                        pickle.dump(done, fh)
                if progress is not None:
                    print(progress(job, res), flush=True)
    return {key(j): done[key(j)] for j in jobs if key(j) in done}
