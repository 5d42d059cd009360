//! Sets `cfg(policy_core_dsp)` where every core of the target has the Arm DSP extension (SMLAD,
//! SXTB16), so `quant::matvec_i8` uses the SMLAD kernel there: ARMv7E-M (`thumbv7em-*`, the
//! Cortex-M4 and the TurtleBot3's Cortex-M7), or any Arm target whose `target_feature`s name `dsp`
//! (nightly). Stable rustc does not expose `cfg(target_feature = "dsp")` (an unstable Arm
//! feature), hence the target name.
use std::env;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(policy_core_dsp)");
    println!("cargo::rerun-if-changed=build.rs");
    let arm = env::var("CARGO_CFG_TARGET_ARCH").as_deref() == Ok("arm");
    let v7em = env::var("TARGET").is_ok_and(|t| t.starts_with("thumbv7em"));
    let dsp_feature =
        env::var("CARGO_CFG_TARGET_FEATURE").is_ok_and(|f| f.split(',').any(|f| f == "dsp"));
    if arm && (v7em || dsp_feature) {
        println!("cargo::rustc-cfg=policy_core_dsp");
    }
}
