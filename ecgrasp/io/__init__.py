"""I/O layer: recorded RGB-D logs in, stage artifacts in and out. Algorithms never import it."""
