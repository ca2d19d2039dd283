"""Cleaning the frame: which pixels, one pass of sums, the sky, sharp defects, fixed
patterns and the detector's own pattern; the clean projections (`projections.project`)."""
