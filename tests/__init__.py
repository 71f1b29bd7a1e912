"""cg-marl tests."""
