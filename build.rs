//! Build script: gives the C shared library a SONAME on Linux, so that programs linked against
//! `-lacdep` record the ABI version (`libacdep.so.0.1` for the 0.1.x releases: before 1.0 every
//! minor release may change the ABI) and an installed tree can hold several versions side by side
//! (`scripts/install.sh` installs the versioned file and the two links). No other effect.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        let major = std::env::var("CARGO_PKG_VERSION_MAJOR").unwrap_or_else(|_| "0".into());
        let minor = std::env::var("CARGO_PKG_VERSION_MINOR").unwrap_or_else(|_| "0".into());
        let abi = if major == "0" {
            format!("0.{minor}")
        } else {
            major
        };
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libacdep.so.{abi}");
    }
}
