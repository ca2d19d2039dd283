"""The coarse match: the projections' correlation and its sub-pixel peak, and for faint,
sparse or turned fields the match by stars and the 2-D (binned) match."""
