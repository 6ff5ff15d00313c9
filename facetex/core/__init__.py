"""Foundations: errors, parallel work, progress, atomic file writes (layer 1)."""
