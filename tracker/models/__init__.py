"""The Siamese tip-tracking network: backbone, neck, DEAN, transformer, correlation, heads."""
