"""Reliability under bad input and faults: frame and configuration fuzzing, fault injection,
signals and soak (figures in docs/RELIABILITY.md)."""
