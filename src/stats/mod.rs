//! Statistics over Monte Carlo outcomes (polars).
