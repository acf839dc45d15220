"""One-off diagnostics quoted in docs (each runnable with ``python -m benchmarks.diagnostics.<name>``)."""
