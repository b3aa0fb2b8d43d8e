"""The simulated work cell (placeholder docstring, see below)."""
