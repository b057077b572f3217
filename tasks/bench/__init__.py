"""The synthetic benchmark: MuJoCo world, task generation, simulated editor and depth models."""
