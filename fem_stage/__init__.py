"""fem_stage package."""
