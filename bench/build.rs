//! Build script: libtorch link settings (see the torch-link crate).
fn main() {
    torch_link::emit();
}
