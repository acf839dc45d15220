"""Benchmarks and the report reproduction: ``python -m benchmarks <subcommand>``."""
