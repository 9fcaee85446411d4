"""Stage glue: read logs/artifacts, call the pure algorithms, build and write artifacts."""
