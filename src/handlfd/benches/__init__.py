"""Benchmarks behind `handlfd bench`: the whole pipeline on synthesized recordings."""
