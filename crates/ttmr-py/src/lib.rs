//! Python bindings of ttmr (placeholder until the Python issue).
