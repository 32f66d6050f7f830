"""Vehicle control."""
