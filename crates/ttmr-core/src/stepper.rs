//! Embedding API for planners (being written).
