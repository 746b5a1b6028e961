"""Host benchmarks (``dome bench ingest``)."""
