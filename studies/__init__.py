"""The scientific experiments behind facetex's defaults; run each as ``python -m studies.NAME`` from the
repository's root (they import the installed facetex). Timings live in ``benchmarks/``."""
