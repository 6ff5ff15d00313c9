"""Statistics: PCA and the statistical face model (layer 5)."""
