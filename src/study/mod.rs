//! Study files: schema, validation, sampling.
