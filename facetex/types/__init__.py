"""Data types: templates, layouts, faces and option objects (layer 2)."""
