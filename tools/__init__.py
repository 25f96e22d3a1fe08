"""gem3d data science: synthesis, capture, registration, manifold, recognition, editing, CLI."""
