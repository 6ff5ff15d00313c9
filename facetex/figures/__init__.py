"""Figures: template overlays, labels, contact sheets and charts (layer 5)."""
