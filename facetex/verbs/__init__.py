"""Verbs: one declaration per verb, below the command line, the Python API and job files (layer 7)."""
