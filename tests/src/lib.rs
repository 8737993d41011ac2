//! Integration tests of tinyrl live in `tests/`; this library is empty.
