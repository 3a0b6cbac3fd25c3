//! Bakes an rpath to libtorch's lib dir (from torch-sys, i.e. the bootstrap venv) into the
//! learner's binaries, tests and benches, so none needs LD_LIBRARY_PATH; and compiles
//! `csrc/optim.cpp` (libtorch's fused Adam, which tch does not bind) against the same
//! libtorch headers. Without the `torch` feature (the drive-only build) there is nothing
//! to do.
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=csrc/optim.cpp");
    if std::env::var_os("CARGO_FEATURE_TORCH").is_none() {
        return;
    }
    println!("cargo:rerun-if-env-changed=LIBTORCH_CXX11_ABI");
    let lib = PathBuf::from(
        std::env::var("DEP_TCH_LIBTORCH_LIB")
            .expect("torch-sys did not report libtorch's lib dir (DEP_TCH_LIBTORCH_LIB)"),
    );
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
    let include = lib
        .parent()
        .map(|root| root.join("include"))
        .unwrap_or_default();
    // torch-sys builds with this ABI unless told otherwise; both sides must agree.
    let abi = std::env::var("LIBTORCH_CXX11_ABI").unwrap_or_else(|_| "1".into());
    cc::Build::new()
        .cpp(true)
        .pic(true)
        .std("c++20")
        .include(&include)
        .include(include.join("torch/csrc/api/include"))
        .define("_GLIBCXX_USE_CXX11_ABI", abi.as_str())
        .define("GLOG_USE_GLOG_EXPORT", None)
        .opt_level(2)
        .warnings(false)
        .file("csrc/optim.cpp")
        .compile("pernav_optim");
    println!("cargo:rustc-link-search=native={}", lib.display());
    for name in ["torch_cpu", "c10"] {
        println!("cargo:rustc-link-lib=dylib={name}");
    }
}
