//! Statistics tests.
