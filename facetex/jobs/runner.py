"""Running a job: items in dependency order, on all cores or a Dask cluster, resumable, reported.

- **Keys.** An item's key is a hash of the facetex version, its verb, its
  options and the *content* of every input (image and template bytes), so
  an item whose inputs and options have not changed is recognised however
  its files were made.
- **Resume.** ``OUTPUT/manifest.jsonl`` gets one line per finished item
  (key, inputs with hashes, options, outputs with hashes, seconds, status,
  error). An item whose key is recorded as done, with its outputs present
  and unchanged, is skipped. Outputs are written atomically, so a run killed
  at any moment leaves only whole files, and running the job again finishes
  the rest with outputs identical to an uninterrupted run.
- **Provenance.** Every PNG written by a job carries a ``facetex`` text
  chunk: the version, verb, options and the hashes of its inputs.
- **Parallel.** Items of a step run on ``jobs`` threads (the verbs release
  the GIL in their loops), or, with a scheduler address, as tasks on a Dask
  distributed cluster sharing the file system. A failing item never stops
  the others; the exit code is non-zero if any failed.
"""

from __future__ import annotations

import functools
import hashlib
import html
import itertools
import json
import os
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from facetex.core.errors import FacetexError
from facetex.jobs.plan import Item, Plan
from facetex.io.tem import tem_path_for

MANIFEST = "manifest.jsonl"
REPORT = "report.html"


_hashes: dict[tuple, str] = {}


def file_hash(path: Path) -> str:
    """SHA-256 of a file's bytes (remembered by path, size and modification time: a prototype used by
    every item is read once)."""
    st = os.stat(path)
    key = (str(path), st.st_size, st.st_mtime_ns)
    if key in _hashes:
        return _hashes[key]
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    _hashes[key] = h.hexdigest()
    return _hashes[key]


def _input_hashes(item: Item) -> list[dict]:
    out = []
    for p in item.inputs:
        entry = {"file": p.name, "sha256": file_hash(p)}
        tem = tem_path_for(p)
        if tem.exists() and tem != p:
            entry["tem_sha256"] = file_hash(tem)
        out.append(entry)
    return out


def item_key(item: Item, inputs: list[dict], root: Path) -> str:
    from facetex import __version__

    canon = {"facetex": __version__, "verb": item.verb, "options": item.options, "inputs": inputs,
             "outputs": [_rel(o, root) for o in item.outputs]}
    return hashlib.sha256(json.dumps(canon, sort_keys=True, default=str).encode()).hexdigest()


def _rel(p: Path, root: Path) -> str:
    try:
        return str(p.resolve().relative_to(root.resolve()))
    except ValueError:
        return str(p)


#: Verbs whose item is a sum over many faces: on a cluster, the item runs in
#: the job's own process and its members are summed on the workers.
REDUCTIONS = {"average"}


@functools.lru_cache(maxsize=1)
def _parser():
    """The command-line parser, built once per process (building it costs 25 ms of Python per item)."""
    from facetex.cli.main import build_parser

    return build_parser()


_parser_lock = threading.Lock()


def run_item(argv: list[str], alone: bool = True, info: dict | None = None,
             client=None) -> tuple[str, str | None, float]:
    """Run one item's command line in this process: ``(status, error, seconds)``.

    ``alone=False``: other items run beside this one, filling the cores, so the
    item's own work stays in its thread (see :func:`facetex.core.parallel.serial`).
    ``info``: the provenance every PNG output carries (a text chunk, written with the image).
    ``client``: a Dask client the item's reductions are spread over (see :data:`REDUCTIONS`).
    A module-level function of plain values, so a Dask worker can run it too.
    """
    from contextlib import nullcontext

    from facetex.io.images import provenance
    from facetex.core.parallel import cluster, serial

    t0 = time.perf_counter()
    try:
        with _parser_lock:
            args = _parser().parse_args(argv)
        with (nullcontext() if alone else serial()), (nullcontext() if info is None else provenance(info)), \
                (nullcontext() if client is None else cluster(client)):
            args.func(args)
        return "done", None, time.perf_counter() - t0
    except FacetexError as exc:
        return "failed", str(exc), time.perf_counter() - t0
    except MemoryError:
        return "failed", "out of memory", time.perf_counter() - t0
    except OSError as exc:
        return "failed", f"{exc.filename or ''}: {exc.strerror or exc}", time.perf_counter() - t0


def read_provenance(png: str | os.PathLike) -> dict | None:
    """The ``facetex`` text chunk of a PNG written by a job, or None."""
    from facetex.io.images import PROVENANCE_KEY, read_png_text

    text = read_png_text(Path(png).read_bytes(), PROVENANCE_KEY)
    return None if text is None else json.loads(text)


@dataclass
class Summary:
    done: int = 0
    skipped: int = 0
    failed: list = field(default_factory=list)
    seconds: float = 0.0
    records: list = field(default_factory=list)

    def line(self) -> str:
        return (f"{self.done} done, {self.skipped} skipped (already done), {len(self.failed)} failed "
                f"in {self.seconds:.1f} s")


class Manifest:
    """The append-only record of finished items (one JSON object per line)."""

    def __init__(self, root: Path):
        self.path = root / MANIFEST
        self.done: dict[str, dict] = {}
        if self.path.exists():
            for line in self.path.read_text(encoding="utf-8", errors="replace").splitlines():
                try:
                    rec = json.loads(line)
                except ValueError:
                    continue  # a line cut short by a killed run
                if rec.get("status") == "done":
                    self.done[rec["key"]] = rec
                else:
                    self.done.pop(rec.get("key"), None)

    def finished(self, key: str) -> bool:
        rec = self.done.get(key)
        if rec is None:
            return False
        for out in rec["outputs"]:
            p = self.path.parent / out["file"]
            if not p.exists() or file_hash(p) != out["sha256"]:
                return False
        return True

    def append(self, record: dict) -> None:
        line = json.dumps(record, sort_keys=True) + "\n"
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(line)
            fh.flush()
            os.fsync(fh.fileno())
        if record["status"] == "done":
            self.done[record["key"]] = record


def run_plan(plan: Plan, *, jobs: int | None = None, scheduler: str | None = None, progress: bool = True,
             warn=None) -> Summary:
    """Run every item of ``plan`` not already done; return what happened."""
    from facetex.core.files import make_folder

    warn = warn or (lambda line: print(f"facetex: {line}", file=sys.stderr))
    root = make_folder(plan.root)
    manifest = Manifest(root)
    summary = Summary()
    t0 = time.perf_counter()
    client = _dask_client(scheduler) if scheduler else None
    try:
        _run_steps(plan, jobs, client, progress, warn, manifest, summary, root)
    finally:
        if client is not None:
            client.close()
    summary.seconds = time.perf_counter() - t0
    write_report(plan, summary, root)
    return summary


def _provenance(item: Item, inputs: list[dict]) -> dict:
    """What each PNG of ``item`` records of how it was made."""
    from facetex import __version__

    return {"facetex": __version__, "verb": item.verb, "step": item.step, "options": item.options, "inputs": inputs}


def _run_steps(plan, jobs, client, progress, warn, manifest, summary, root) -> None:
    import cv2

    from facetex.core.files import make_folder
    from facetex.core.parallel import default_workers
    from facetex.core.progress import track

    opencv_threads = cv2.getNumThreads()
    failed_steps: set[str] = set()
    for step in plan.steps:
        todo = []
        for item in step.items:
            missing = [p for p in item.inputs if not p.exists()]
            if missing:
                why = f"input {missing[0].name} is missing" + (
                    f" (step {', '.join(sorted(item.after & failed_steps))} failed)" if item.after & failed_steps else "")
                summary.failed.append((item, why))
                warn(f"error: step {step.name!r} item {item.label}: {why}")
                continue
            inputs = _input_hashes(item)
            key = item_key(item, inputs, root)
            if manifest.finished(key):
                summary.skipped += 1
                continue
            for o in item.outputs:
                make_folder(o.parent)
            todo.append((item, inputs, key))
        if client is not None:
            from distributed import as_completed as dask_completed

            # A reduction runs here and spreads its members over the cluster (map-reduce);
            # any other item is one task on a worker.
            futures = {client.submit(run_item, it.argv, False, _provenance(it, inp), pure=False): (it, inp, key)
                       for it, inp, key in todo if it.verb not in REDUCTIONS}
            reductions = [(it, inp, key) for it, inp, key in todo if it.verb in REDUCTIONS]
            results = itertools.chain(
                ((job, run_item(job[0].argv, True, _provenance(job[0], job[1]), client)) for job in reductions),
                ((futures[f], f.result()) for f in dask_completed(list(futures))))
        else:
            workers = min(jobs or default_workers(), max(1, len(todo)))
            pool = ThreadPoolExecutor(max_workers=workers)
            if workers > 1:
                cv2.setNumThreads(1)  # the items fill the cores; OpenCV's own pool would only contend with them
            futs = {pool.submit(run_item, it.argv, workers == 1, _provenance(it, inp)): (it, inp, key)
                    for it, inp, key in todo}
            results = ((futs[f], f.result()) for f in as_completed(futs))
        for (item, inputs, key), (status, error, seconds) in track(results, len(todo), step.name, progress):
            outputs = []
            if status == "done":
                try:
                    for o in item.outputs:
                        outputs.append({"file": _rel(o, root), "sha256": file_hash(o)})
                except (OSError, FacetexError) as exc:
                    status, error = "failed", f"an output is missing or unreadable ({exc})"
            record = {"key": key, "step": item.step, "item": item.label, "verb": item.verb,
                      "inputs": [dict(i, path=str(p)) for i, p in zip(inputs, item.inputs)],
                      "options": item.options, "outputs": outputs, "seconds": round(seconds, 3),
                      "status": status, "error": error}
            manifest.append(record)
            summary.records.append(record)
            if status == "done":
                summary.done += 1
            else:
                summary.failed.append((item, error))
                failed_steps.add(step.name)
                warn(f"error: step {step.name!r} item {item.label}: {error}")
        if client is None:
            pool.shutdown()
            cv2.setNumThreads(opencv_threads)


def _dask_client(address: str):
    try:
        from distributed import Client
    except ImportError:
        raise FacetexError("--scheduler needs Dask: pip install 'facetex[dask]'") from None
    try:
        return Client(address, timeout=10)
    except (OSError, TimeoutError) as exc:
        raise FacetexError(f"cannot reach the Dask scheduler at {address} ({exc})") from None


def write_report(plan: Plan, summary: Summary, root: Path) -> Path:
    """``OUTPUT/report.html``: the summary, a thumbnail of every output, the failures."""
    from facetex.core.files import atomic_write_bytes

    rows = []
    for rec in summary.records:
        thumbs = "".join(f'<a href="{html.escape(o["file"])}"><img src="{html.escape(o["file"])}" '
                         f'loading="lazy" title="{html.escape(o["file"])}"></a>'
                         for o in rec["outputs"] if o["file"].lower().endswith((".png", ".jpg", ".jpeg", ".gif")))
        err = f'<span class="err">{html.escape(rec["error"] or "")}</span>' if rec["status"] != "done" else ""
        rows.append(f"<tr><td>{html.escape(rec['step'])}</td><td>{html.escape(rec['item'])}</td>"
                    f"<td>{rec['status']}</td><td>{rec['seconds']:.2f}</td><td>{thumbs}{err}</td></tr>")
    failures = "".join(f"<li>step {html.escape(it.step)} item {html.escape(it.label)}: {html.escape(str(e))}</li>"
                       for it, e in summary.failed)
    page = f"""<!doctype html><meta charset="utf-8"><title>facetex job {html.escape(plan.path.name)}</title>
<style>body{{font:14px sans-serif;margin:2em}}img{{height:96px;margin:2px;border:1px solid #ccc}}
td{{padding:4px 8px;vertical-align:top;border-bottom:1px solid #eee}}.err{{color:#b00}}</style>
<h1>facetex job {html.escape(plan.path.name)}</h1><p>{html.escape(summary.line())}</p>
{'<h2>Failures</h2><ul>' + failures + '</ul>' if failures else ''}
<h2>Items run</h2><table><tr><th>step</th><th>item</th><th>status</th><th>s</th><th>outputs</th></tr>
{''.join(rows)}</table>
"""
    out = root / REPORT
    atomic_write_bytes(out, page.encode("utf-8"))
    return out
