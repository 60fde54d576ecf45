//! Study-file tests.
