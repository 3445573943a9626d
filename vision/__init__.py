"""Input maps, regions, features and recognition (issues 4 and 6)."""
