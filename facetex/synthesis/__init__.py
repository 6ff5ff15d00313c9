"""Face operations: prototypes, transforms, morphs and caricatures, mirror and symmetrise (layer 5)."""
