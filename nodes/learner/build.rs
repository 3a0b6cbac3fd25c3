//! Bakes an rpath to libtorch's lib dir (from torch-sys, i.e. the bootstrap venv) into the
//! learner's binaries, tests and benches, so none needs LD_LIBRARY_PATH.
fn main() {
    if let Ok(dir) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
