//! Puts libtorch's library folder on the rpath of every binary and test binary of this crate, so
//! they run without `LD_LIBRARY_PATH`, and hands libtorch's version to the crate
//! (`TURTLENAV_LIBTORCH_VERSION`, recorded in each run's `machines.csv`). torch-sys links libtorch
//! but sets no rpath on the final binary; it exports the folder to crates that depend on it
//! directly as `DEP_TCH_LIBTORCH_LIB` (its `links` key is `tch`).

use std::path::Path;

fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    let version = match std::env::var("DEP_TCH_LIBTORCH_LIB") {
        Ok(dir) => {
            println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
            libtorch_version(Path::new(&dir))
        }
        Err(_) => {
            println!(
                "cargo:warning=torch-sys exported no DEP_TCH_LIBTORCH_LIB: binaries need \
                 LD_LIBRARY_PATH"
            );
            None
        }
    };
    println!(
        "cargo:rustc-env=TURTLENAV_LIBTORCH_VERSION={}",
        version.as_deref().unwrap_or("unknown")
    );
}

/// The version of the libtorch in `lib`: a PyPI wheel's `torch/version.py` (`__version__ =
/// '2.15.0+cu132'`) or a libtorch archive's `build-version`, both beside `lib`.
fn libtorch_version(lib: &Path) -> Option<String> {
    let root = lib.parent()?;
    if let Ok(text) = std::fs::read_to_string(root.join("build-version")) {
        return Some(text.trim().to_string());
    }
    let text = std::fs::read_to_string(root.join("version.py")).ok()?;
    let line = text.lines().find(|l| l.starts_with("__version__"))?;
    Some(
        line.split_once('=')?
            .1
            .trim()
            .trim_matches('\'')
            .trim_matches('"')
            .to_string(),
    )
}
