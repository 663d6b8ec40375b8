//! Studies built from many runs.
