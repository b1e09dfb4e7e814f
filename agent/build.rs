//! Build script: libtorch link settings (see link.rs).
include!("link.rs");
