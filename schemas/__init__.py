"""Versioned schema documents of the gem3d file kinds (package data)."""
