"""sph_core package."""
