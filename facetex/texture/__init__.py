"""Texture: the wavelet pyramid, smoothed magnitudes and their rescaling, soft regions (layer 4)."""
