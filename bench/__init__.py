"""Benchmarks: each module prints one JSON object on stdout (``python -m bench.<name>``)."""
