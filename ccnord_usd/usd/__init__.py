"""Writing, reading and validating the USD side: scene stages, shared asset layers, validation."""
