"""dem_stage package."""
