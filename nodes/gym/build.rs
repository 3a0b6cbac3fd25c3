//! An rpath to libtorch's lib dir (the bootstrap venv's torch, from torch-sys) in the
//! extension, as the learner's binaries have: the module loads without LD_LIBRARY_PATH.
fn main() {
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
    }
}
