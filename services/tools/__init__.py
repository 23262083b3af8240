"""Tools that look at runs: headless video, gait diagrams and other figures of the paper."""
