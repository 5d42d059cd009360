//! Puts `memory.x` where the linker finds it (cortex-m-rt's `link.x` includes it), and copies the
//! test vectors into OUT_DIR for `include_bytes!`: from `$M7_VECTORS_DIR` if set (run-m7.sh uses it
//! for its tampered-vector self-check), else from `vectors/` (written by `gen/`).
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("memory.x is next to Cargo.toml");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-env-changed=M7_VECTORS_DIR");
    let dir = env::var_os("M7_VECTORS_DIR").map_or_else(|| PathBuf::from("vectors"), PathBuf::from);
    for name in ["model.tb3q", "frames.tb3v", "states.tb3s"] {
        let src = dir.join(name);
        println!("cargo:rerun-if-changed={}", src.display());
        // Only the firmware embeds them; the host generator that writes them builds this crate's
        // library first, when they may not exist yet.
        if env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("none") {
            fs::copy(&src, out.join(name)).unwrap_or_else(|e| {
                panic!(
                    "{}: {e} (run tools/qemu/run-m7.sh, which writes the vectors)",
                    src.display()
                )
            });
        }
    }
}
