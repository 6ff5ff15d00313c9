"""The everyday commands, timed whole as a user runs them, A/B against another commit in one run.

    python benchmarks/bench_speed.py [--runs 5] [--against HEAD~1] [--original ROW=COMMAND ...]

Rows (1350 x 1350 London faces, this machine's cores):

- ``average``: ``facetex average`` of the 23 faces aged <= 22;
- ``textured average``: the same with ``--texture``;
- ``textured transform``: ``facetex run`` of a 20-item job transforming faces by textured
  young and old prototypes (built beforehand, not timed), per item;
- ``help``: ``facetex --help`` (start-up).

``--against REV`` checks REV out in a temporary git worktree and runs the same commands with
that tree's ``facetex`` (``PYTHONPATH``), the two interleaved run by run, so both see the same
machine. ``--original ROW=COMMAND`` times another program for a row: COMMAND is a shell
command in which ``{faces}`` (the members, space separated), ``{out}`` (an output folder) and
``{job}`` are replaced, e.g. the original Java library's command for the same work (nothing
is fetched: point it at a jar you have). Without it the original library's column shows the
figures measured on this machine when the speed goal was set (issue 31), marked ``*``.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import ROOT, all_faces, table, young_and_old

#: Seconds the original Java library took on this machine (issue 31); per item for the job.
QUOTED = {"average": 7.43, "textured average": 11.6, "textured transform": 2.5, "help": None}
#: The goals, seconds.
GOALS = {"average": 0.74, "textured average": 1.16, "textured transform": 0.18, "help": 0.25}
JOB_ITEMS = 20


def run(argv, env=None, cwd=None, shell=False) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run(argv, env=env, cwd=cwd, shell=shell, stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.exit(f"benchmark command failed ({proc.returncode}): {argv if shell else ' '.join(argv[:4])}...\n"
                 f"{proc.stderr[-2000:]}")
    return wall


def environment(tree: Path | None) -> dict:
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = str(tree)
    return env


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=5, help="runs per command (median; default 5)")
    ap.add_argument("--against", metavar="REV", help="also time this commit's facetex (e.g. HEAD~1)")
    ap.add_argument("--original", action="append", default=[], metavar="ROW=COMMAND",
                    help="time COMMAND as the original library's figure for ROW")
    args = ap.parse_args()
    original = dict(o.split("=", 1) for o in args.original)
    unknown = set(original) - set(QUOTED)
    if unknown:
        sys.exit(f"--original: unknown row {sorted(unknown)[0]!r} (rows: {', '.join(QUOTED)})")
    young, old = young_and_old()
    subjects = all_faces()[:JOB_ITEMS]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        trees = {"now": None}
        if args.against:
            other = tmp / "against"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "-q", "--detach", str(other), args.against],
                           check=True)
            trees[args.against] = other
        try:
            rows = measure_all(tmp, trees, young, old, subjects, args.runs, original)
        finally:
            if args.against:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(trees[args.against])],
                               check=False)
    header = ["row", "original s"] + [f"{name} s" for name in trees] + ["x original", "goal s"]
    if args.against:
        header.insert(len(trees) + 2, f"{args.against} / now")
    table(rows, tuple(header))
    print(f"\nmedian of {args.runs} runs; {os.cpu_count()} cores; * = the original library's figure quoted "
          "from issue 31 (pass --original to time it here)")


def measure_all(tmp, trees, young, old, subjects, runs, original):
    py = sys.executable
    cwd = tmp  # not the repository: `python -m facetex` takes the package from PYTHONPATH or the install
    prototypes = {}
    for name, tree in trees.items():
        env = environment(tree)
        for label, members in (("young", young), ("old", old)):
            out = tmp / f"{label}_{len(prototypes)}.png"
            run([py, "-m", "facetex", "average", "--texture", *members, "-o", str(out), "-q"], env, cwd)
            prototypes[name, label] = out
    commands = {}
    for name, tree in trees.items():
        job = tmp / f"job_{name.replace('/', '_')}.toml"
        job.write_text("[job]\noutput = \"out\"\n\n[[step]]\nname = \"older\"\nverb = \"transform\"\n"
                       f"inputs = {json.dumps(subjects)}\nfrom = \"{prototypes[name, 'young']}\"\n"
                       f"to = \"{prototypes[name, 'old']}\"\n")
        commands[name] = {
            "average": lambda k, n=name: [py, "-m", "facetex", "average", *young, "-o", str(tmp / f"a_{k}.png"), "-q"],
            "textured average": lambda k, n=name: [py, "-m", "facetex", "average", "--texture", *young, "-o",
                                                   str(tmp / f"t_{k}.png"), "-q"],
            "textured transform": lambda k, j=job: [py, "-m", "facetex", "run", str(j), "-o", str(tmp / f"job_{k}"),
                                                    "-q"],
            "help": lambda k: [py, "-m", "facetex", "--help"],
        }
    rows = []
    for row in QUOTED:
        per = JOB_ITEMS if row == "textured transform" else 1
        walls = {name: [] for name in trees}
        orig = []
        for r in range(runs):
            for name, tree in trees.items():
                walls[name].append(run(commands[name][row](f"{name.replace('/', '_')}{r}"), environment(tree), tmp)
                                   / per)
            if row in original:
                cmd = original[row].format(faces=" ".join(map(shlex.quote, young)), out=shlex.quote(str(tmp / "orig")),
                                           job=shlex.quote(str(tmp / "job_now.toml")))
                orig.append(run(cmd, shell=True, cwd=tmp) / per)
        med = {name: statistics.median(v) for name, v in walls.items()}
        base = statistics.median(orig) if orig else QUOTED[row]
        now = med["now"]
        cells = [row + (" (per item)" if per > 1 else ""),
                 "" if base is None else f"{base:.2f}" + ("" if orig else "*")]
        cells += [f"{med[name]:.3f}" for name in trees]
        if len(trees) > 1:
            other = [n for n in trees if n != "now"][0]
            cells.append(f"{med[other] / now:.2f}")
        cells += ["" if base is None else f"{base / now:.1f}x", f"<= {GOALS[row]:.2f}"]
        rows.append(tuple(cells))
    return rows


if __name__ == "__main__":
    main()
