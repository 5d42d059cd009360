//! Puts libtorch's library folder on the rpath of every binary and test binary of this crate, so
//! they run without `LD_LIBRARY_PATH`. torch-sys links libtorch but sets no rpath on the final
//! binary; it exports the folder to crates that depend on it directly as `DEP_TCH_LIBTORCH_LIB`
//! (its `links` key is `tch`).

fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    match std::env::var("DEP_TCH_LIBTORCH_LIB") {
        Ok(dir) => println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}"),
        Err(_) => println!(
            "cargo:warning=torch-sys exported no DEP_TCH_LIBTORCH_LIB: binaries need LD_LIBRARY_PATH"
        ),
    }
}
