"""Formats at the edges: images, .tem files, model files, WebMorph batch files (layer 3)."""
