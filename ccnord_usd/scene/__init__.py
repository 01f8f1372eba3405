"""Scene description (pure data) and its procedural generation."""
