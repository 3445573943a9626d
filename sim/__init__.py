"""The simulator: physics (pybullet), and later rendering, the env and scoring."""
