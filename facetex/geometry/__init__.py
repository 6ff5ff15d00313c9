"""Geometry: alignment, warps, masks, affine image operations (layer 4)."""
