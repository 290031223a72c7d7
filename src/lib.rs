//! Integration tests of the co-simulation live in `tests/`.
