"""gem3d command line."""
