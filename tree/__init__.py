"""Offline compilation of the interpretation tree from a CAD part (issue 5)."""
