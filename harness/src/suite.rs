//! A benchmark suite as data. The schema, its reader and its checks live in
//! `sim::suite` (one schema for every reader: the benchmarks, `sim routes`,
//! the Python environment); re-exported here, where the benchmarks' code
//! names them.

pub use sim::suite::{Benchmark, Condition, Suite, SuiteError, Task, Timeout};
