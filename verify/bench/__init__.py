"""Benchmarks: what they measure and compute (the commands are in :mod:`verify.cli.bench`, their
tables and files in :mod:`verify.report.bench`)."""
