"""Benchmarks and evaluation data that are not part of the installed tool."""
