//! Link-time settings for every crate whose binaries load libtorch (agent,
//! bench), called from their build scripts: Cargo does not pass a build
//! script's link arguments on to dependent crates, so each crate that links
//! a binary against libtorch emits them itself.
//!
//! - An rpath to libtorch's lib/ so binaries start without LD_LIBRARY_PATH.
//! - libtorch_cuda forced into the binary: nothing references its symbols
//!   directly (CUDA kernels register themselves when the library loads), so
//!   the linker's default --as-needed drops it and `tch::Cuda::is_available()`
//!   answers false even on a GPU machine.

/// Prints the `cargo:` lines for libtorch at `$LIBTORCH`; nothing when it
/// is unset (torch-sys then reports the missing libtorch itself).
pub fn emit() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    let Some(root) = std::env::var_os("LIBTORCH") else {
        // torch-sys itself reports a missing libtorch, with its own message.
        return;
    };
    let lib = std::path::Path::new(&root).join("lib");
    let lib = lib.canonicalize().unwrap_or(lib);
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
    if lib.join("libtorch_cuda.so").exists() {
        println!(
            "cargo:rustc-link-arg=-Wl,--no-as-needed,-L{},-ltorch_cuda,--as-needed",
            lib.display()
        );
    }
}
