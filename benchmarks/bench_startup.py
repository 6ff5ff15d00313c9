"""How long facetex takes to start: the help, the version, `import facetex`.

    python benchmarks/bench_startup.py [--runs 9]

Each command runs as a fresh process (median wall time and peak memory of ``--runs`` runs). Declaring the
verbs imports no array library, so the help is the interpreter's start-up and the parser; the console
script (``facetex``) is measured beside ``python -m facetex``.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from common import measure, runs_argument, table


def main() -> None:
    runs = runs_argument(__doc__) * 3
    script = shutil.which("facetex") or str(Path(sys.executable).with_name("facetex"))
    cases = [
        ("python -c pass (the interpreter alone)", [sys.executable, "-c", "pass"]),
        ("python -c 'import facetex'", [sys.executable, "-c", "import facetex"]),
        ("facetex --version", [script, "--version"]),
        ("facetex --help", [script, "--help"]),
        ("facetex transform --help", [script, "transform", "--help"]),
        ("python -m facetex --help", [sys.executable, "-m", "facetex", "--help"]),
        ("python -c 'import facetex; facetex.transform' (the engine)",
         [sys.executable, "-c", "import facetex; facetex.transform"]),
    ]
    rows = []
    for name, argv in cases:
        wall, rss = measure(argv, runs)
        rows.append((name, f"{wall:.3f} s", f"{rss:.0f} MB"))
    table(rows, (f"start-up, median of {runs}", "wall", "peak memory"))


if __name__ == "__main__":
    main()
