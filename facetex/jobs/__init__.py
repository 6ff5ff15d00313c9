"""Jobs: job and WebMorph batch files to plans, resumable runs, manifests and reports (layer 8)."""
