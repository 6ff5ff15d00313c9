"""Running a job: items in dependency order, on all cores or a Dask cluster, resumable, reported.

- **Keys.** An item's key is a hash of the facetex version, its verb, its
  typed values in canonical form (``shape = 1`` and ``shape = 1.0`` are one
  item) and the *content* of every file it reads (image and template bytes),
  so an item whose inputs and options have not changed is recognised however
  its files were made.
- **Resume.** ``OUTPUT/manifest.jsonl`` gets one line per finished item
  (key, inputs with hashes, values, outputs with hashes, seconds, status,
  error). An item whose key is recorded as done, with its outputs present
  and unchanged, is skipped. Outputs are written atomically, so a run killed
  at any moment leaves only whole files, and running the job again finishes
  the rest with outputs identical to an uninterrupted run.
- **Provenance.** Every PNG written by a job carries a ``facetex`` text
  chunk: the version, verb, values and the hashes of its inputs.
- **Parallel.** Items of a step run on ``jobs`` threads, each calling its
  verb in the run's context (:class:`facetex.core.context.Context`), or, with
  a scheduler address, as tasks on a Dask distributed cluster sharing the
  file system (a task receives the verb's name, its values and the run's
  settings: plain values). A failing item never stops the others; the exit
  code is non-zero if any failed.
"""

from __future__ import annotations

import hashlib
import html
import itertools
import json
import os
import sys
import time
import signal
import threading
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from facetex.core.errors import FacetexError
from facetex.io.names import tem_path_for
from facetex.jobs.plan import Item, Plan

MANIFEST = "manifest.jsonl"
REPORT = "report.html"


def file_hash(path: Path, ctx=None) -> str:
    """SHA-256 of a file's bytes (remembered, by path, size and modification time, in the run's context: a
    prototype used by every item is read once)."""
    from facetex.core.context import current

    cache = (ctx or current()).hashes
    st = os.stat(path)
    key = (str(path), st.st_size, st.st_mtime_ns)
    hit = cache.get(key)
    if hit is not None:
        return hit
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    cache.put(key, h.hexdigest())
    return h.hexdigest()


def _input_hashes(item: Item, ctx) -> list[dict]:
    out = []
    for p in item.files:
        entry = {"file": p.name, "sha256": file_hash(p, ctx)}
        tem = tem_path_for(p)
        if tem.exists() and tem != p:
            entry["tem_sha256"] = file_hash(tem, ctx)
        out.append(entry)
    return out


def _plain_values(item: Item) -> dict:
    """The item's values as canonical JSON data, files named by their name (their content is in the hashes)."""
    values = dict(item.verb.canonical(item.values))
    for p in item.verb.params:
        if p.role in ("face", "file", "output") and isinstance(values.get(p.name), str):
            values[p.name] = Path(values[p.name]).name
    return values


def item_key(item: Item, inputs: list[dict], root: Path) -> str:
    from facetex import __version__

    canon = {"facetex": __version__, "verb": item.verb.job_name, "values": _plain_values(item), "inputs": inputs,
             "settings": {k: v for k, v in sorted(item.settings.items()) if v is not None},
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


def run_item(item: Item, ctx, alone: bool = True) -> tuple[str, str | None, float]:
    """Run one item by calling its verb in this process: ``(status, error, seconds)``.

    ``alone=False``: other items run beside this one, filling the cores, so the item's own work stays in
    its thread (``ctx.serial``).
    """
    t0 = time.perf_counter()
    try:
        settings = ctx.settings.with_(**item.settings)
        with ctx.derive(settings=settings, serial=not alone, quiet=True).active() as here:
            item.verb.run(item.inputs, item.output, item.values, here)
        return "done", None, time.perf_counter() - t0
    except FacetexError as exc:
        return "failed", str(exc), time.perf_counter() - t0
    except MemoryError:
        return "failed", "out of memory", time.perf_counter() - t0
    except OSError as exc:
        return "failed", f"{exc.filename or ''}: {exc.strerror or exc}", time.perf_counter() - t0


def run_remote(verb_name: str, values: dict, inputs: list[str], output: str | None, settings,
               provenance: dict) -> tuple[str, str | None, float]:
    """:func:`run_item` on a Dask worker: plain values in (the verb by name, its values, the run's settings and
    the item's provenance), its own context there."""
    from facetex.core.context import Context
    from facetex.jobs.plan import Item
    from facetex.verbs import verb

    v = verb(verb_name)
    item = Item("", "", v, values, [Path(p) for p in inputs], None if output is None else Path(output), [])
    return run_item(item, Context(settings, provenance=provenance), alone=False)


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
    interrupted: bool = False

    def line(self) -> str:
        return (f"{self.done} done, {self.skipped} skipped (already done), {len(self.failed)} failed "
                f"in {self.seconds:.1f} s")


class Manifest:
    """The append-only record of finished items (one JSON object per line)."""

    def __init__(self, root: Path, ctx=None, warn=None):
        self.path = root / MANIFEST
        self.real_root = Path(os.path.realpath(root))
        self.ctx = ctx
        self.done: dict[str, dict] = {}
        bad = 0
        if self.path.is_file():
            for line in self.path.read_text(encoding="utf-8", errors="replace").splitlines():
                rec = self._record(line)
                if rec is None:
                    bad += line.strip() != ""  # a line cut short by a killed run, or damage: ignored
                    continue
                if rec.get("status") == "done":
                    self.done[rec["key"]] = rec
                else:
                    self.done.pop(rec["key"], None)
        if bad and warn is not None:
            warn(f"{self.path}: {bad} damaged line{'s' * (bad != 1)} ignored (those items are made again)")

    @staticmethod
    def _record(line: str) -> dict | None:
        """A well-formed record of the manifest, or None."""
        try:
            rec = json.loads(line)
        except (ValueError, RecursionError):
            return None
        if not (isinstance(rec, dict) and isinstance(rec.get("key"), str) and isinstance(rec.get("outputs"), list)
                and all(isinstance(o, dict) and isinstance(o.get("file"), str) and isinstance(o.get("sha256"), str)
                        for o in rec["outputs"])):
            return None
        return rec

    def finished(self, key: str) -> bool:
        rec = self.done.get(key)
        if rec is None:
            return False
        for out in rec["outputs"]:
            p = self.path.parent / out["file"]
            real = Path(os.path.realpath(p))
            # only files of this run's folder are ever hashed (a damaged record could name /dev/zero)
            if self.real_root not in real.parents or not real.is_file():
                return False
            if file_hash(p, self.ctx) != out["sha256"]:
                return False
        return True

    def append(self, record: dict) -> None:
        line = json.dumps(record, sort_keys=True) + "\n"
        with open(self.path, "a+b") as fh:
            fh.seek(0, os.SEEK_END)
            if fh.tell():  # a line cut short by a killed run must not swallow this record
                fh.seek(-1, os.SEEK_END)
                if fh.read(1) != b"\n":
                    line = "\n" + line
            fh.write(line.encode("utf-8"))
            fh.flush()
            os.fsync(fh.fileno())
        if record["status"] == "done":
            self.done[record["key"]] = record


def run_plan(plan: Plan, *, jobs: int | None = None, scheduler: str | None = None, progress: bool = True,
             warn=None, context=None) -> Summary:
    """Run every item of ``plan`` not already done, in the run context ``context`` (default: the active one);
    return what happened."""
    from facetex.core.context import current
    from facetex.core.files import make_folder

    ctx = context or current()
    warn = warn or (lambda line: print(f"facetex: {line}", file=sys.stderr))
    root = make_folder(plan.root)
    manifest = Manifest(root, ctx, warn)
    summary = Summary()
    t0 = time.perf_counter()
    client = _dask_client(scheduler) if scheduler else None
    stop = threading.Event()
    try:
        with _stopping_on_signals(stop):
            _run_steps(plan, jobs, client, progress, warn, manifest, summary, root, ctx, stop)
    finally:
        if client is not None:
            client.close()
    summary.interrupted = stop.is_set()
    summary.seconds = time.perf_counter() - t0
    write_report(plan, summary, root)
    return summary


def _provenance(item: Item, inputs: list[dict]) -> dict:
    """What each PNG of ``item`` records of how it was made."""
    from facetex import __version__

    return {"facetex": __version__, "verb": item.verb.job_name, "step": item.step, "options": item.options,
            "inputs": inputs}


@contextmanager
def _stopping_on_signals(stop: threading.Event):
    """Within the block, SIGINT and SIGTERM set ``stop`` instead of raising: the run finishes the items in
    flight, records them, and stops (a second signal stops at once). Outside the main thread: as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set()

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _completed(futures: dict, stop: threading.Event):
    """``(job, result)`` of each future as it finishes; once ``stop`` is set, the ones not started are
    cancelled and only those in flight are waited for."""
    pending = set(futures)
    while pending:
        if stop.is_set():
            for f in pending:
                f.cancel()
            pending = {f for f in pending if not f.cancelled()}
            if not pending:
                return
        done, pending = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
        for f in done:
            if not f.cancelled():
                yield futures[f], f.result()


def _run_steps(plan, jobs, client, progress, warn, manifest, summary, root, ctx, stop=None) -> None:
    import cv2

    from facetex.core.files import make_folder
    from facetex.core.parallel import default_workers
    from facetex.core.progress import track

    stop = stop or threading.Event()
    opencv_threads = cv2.getNumThreads()
    failed_steps: set[str] = set()
    for step in plan.steps:
        todo = []
        for item in step.items:
            missing = [p for p in item.files if not p.exists()]
            if missing:
                why = f"input {missing[0].name} is missing" + (
                    f" (step {', '.join(sorted(item.after & failed_steps))} failed)" if item.after & failed_steps else "")
                summary.failed.append((item, why))
                warn(f"error: step {step.name!r} item {item.label}: {why}")
                continue
            inputs = _input_hashes(item, ctx)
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
            futures = {client.submit(run_remote, it.verb.name, it.values, [str(p) for p in it.inputs],
                                     None if it.output is None else str(it.output), ctx.settings.with_(**it.settings),
                                     _provenance(it, inp), pure=False): (it, inp, key)
                       for it, inp, key in todo if it.verb.name not in REDUCTIONS}
            reductions = [(it, inp, key) for it, inp, key in todo if it.verb.name in REDUCTIONS]
            results = itertools.chain(
                ((job, run_item(job[0], ctx.derive(provenance=_provenance(job[0], job[1]), cluster=client), True))
                 for job in reductions),
                ((futures[f], f.result()) for f in dask_completed(list(futures))))
        else:
            workers = min(jobs or default_workers(), max(1, len(todo)))
            pool = ThreadPoolExecutor(max_workers=workers)
            if workers > 1:
                cv2.setNumThreads(1)  # the items fill the cores; OpenCV's own pool would only contend with them
            futs = {pool.submit(run_item, it, ctx.derive(provenance=_provenance(it, inp)), workers == 1):
                    (it, inp, key) for it, inp, key in todo}
            results = _completed(futs, stop)
        for (item, inputs, key), (status, error, seconds) in track(results, len(todo), step.name, progress):
            outputs = []
            if status == "done":
                try:
                    for o in item.outputs:
                        outputs.append({"file": _rel(o, root), "sha256": file_hash(o, ctx)})
                except (OSError, FacetexError) as exc:
                    status, error = "failed", f"an output is missing or unreadable ({exc})"
            record = {"key": key, "step": item.step, "item": item.label, "verb": item.verb.job_name,
                      "inputs": [dict(i, path=str(p)) for i, p in zip(inputs, item.files)],
                      "options": _plain_values(item), "outputs": outputs, "seconds": round(seconds, 3),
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
            pool.shutdown(cancel_futures=True)
            cv2.setNumThreads(opencv_threads)
        if stop.is_set():
            warn(f"interrupted: the finished items are recorded in {MANIFEST}; run the job again to make the rest")
            return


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
