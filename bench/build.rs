//! Build script: libtorch link settings, shared with the agent crate.
include!("../agent/link.rs");
