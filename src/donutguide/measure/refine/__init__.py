"""The refinement: the projections on the sky both frames cover, their strips, and the
fit on the pixels near stars (tiles, the reference's model, the steps)."""
