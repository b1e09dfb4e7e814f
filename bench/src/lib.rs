//! # bench — closed-loop benchmarks (not yet built)
//!
//! This crate will run NoCrash, Traffic-light, Traffic-school and CoRL2017
//! episodes in closed loop and print the paper's tables (issue 7). Their
//! pose lists already live in `suites/*.ron` and are routed by
//! `sim routes`. It exports nothing yet.
