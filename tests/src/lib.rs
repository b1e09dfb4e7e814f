//! Cross-crate integration tests: what a user does with the three crates
//! together (`tests/pipeline.rs`: collect, train, benchmark), and what holds
//! across them (`tests/suite_routes.rs`, `tests/module_cycles.rs`).
