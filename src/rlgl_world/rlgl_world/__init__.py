"""The game as a whole: scenario, dynamics, referee, world node, recorder, launcher, analysis and replay."""
