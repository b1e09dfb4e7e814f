//! Build script: libtorch link settings for the tests that train and drive
//! a network (see the torch-link crate).
fn main() {
    torch_link::emit();
}
