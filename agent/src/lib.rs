//! # agent — SAM's networks and their training (not yet built)
//!
//! This crate will hold the squeeze and mimic networks, their dataset
//! reader and training on libtorch through `tch` (issue 6). It is kept in
//! the workspace now so the dependency direction `bench → agent → sim` is
//! fixed from the start; it exports nothing yet.
