//! The committed C header `include/acdep.h` is exactly what the pinned cbindgen generates from
//! `src/ffi/` with `cbindgen.toml` (issue 5, item 5). `ACDEP_BLESS=1` rewrites it instead.

use std::path::Path;

/// The header as cbindgen generates it now, with the version macros taken from `Cargo.toml`
/// (through the crate's constants, which `env!` fills at compile time).
fn generated_header() -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(root.join("cbindgen.toml"))
        .expect("cbindgen.toml is a valid cbindgen configuration");
    let version_macros = format!(
        "\n/* Library and ABI version, generated from Cargo.toml. */\n\
         #define ACDEP_VERSION \"{}\"\n\
         #define ACDEP_VERSION_MAJOR {}\n\
         #define ACDEP_VERSION_MINOR {}\n\
         #define ACDEP_VERSION_PATCH {}\n\
         #define ACDEP_ABI_VERSION {}",
        acdep::VERSION,
        acdep::ffi::VERSION_MAJOR,
        acdep::ffi::VERSION_MINOR,
        acdep::ffi::VERSION_PATCH,
        acdep::ffi::ABI_VERSION,
    );
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(root.join("src/ffi/mod.rs"))
        .with_after_include(version_macros)
        .generate()
        .expect("cbindgen parses src/ffi");
    let mut bytes = Vec::new();
    bindings.write(&mut bytes);
    String::from_utf8(bytes).expect("the header is UTF-8")
}

#[test]
fn committed_header_matches_cbindgen() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("include/acdep.h");
    let fresh = generated_header();
    if std::env::var_os("ACDEP_BLESS").is_some() {
        std::fs::write(&path, &fresh).expect("write include/acdep.h");
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    if committed != fresh {
        let first_difference = committed
            .lines()
            .zip(fresh.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(committed.lines().count().min(fresh.lines().count()));
        panic!(
            "include/acdep.h is out of date (first difference at line {}): regenerate it with \
             `ACDEP_BLESS=1 cargo test --release --test ffi_header` and commit it",
            first_difference + 1
        );
    }
}

#[test]
fn header_declares_every_export_and_status() {
    let header = generated_header();
    for function in [
        "acdep_version",
        "acdep_abi_version",
        "acdep_status_name",
        "acdep_last_error",
        "acdep_config_init",
        "acdep_sim_create_default",
        "acdep_sim_create_from_toml",
        "acdep_sim_create_from_file",
        "acdep_sim_create_from_config",
        "acdep_sim_clone",
        "acdep_sim_free",
        "acdep_sim_set_field",
        "acdep_sim_get_field",
        "acdep_sim_step",
        "acdep_sim_advance_to",
        "acdep_sim_time",
        "acdep_sim_steps_taken",
        "acdep_sim_particle_count",
        "acdep_sim_get_particles",
        "acdep_sim_pair_angle",
        "acdep_sim_save_state",
        "acdep_sim_restore_state",
        "acdep_sim_last_error",
    ] {
        assert!(
            header.contains(&format!(" {function}(")) || header.contains(&format!("*{function}(")),
            "{function} is missing from the header"
        );
    }
    for status in acdep::ffi::AcdepStatus::ALL {
        let line = format!("{} = {},", status.name(), status as i32);
        assert!(
            header.contains(&line),
            "`{line}` is missing from the header"
        );
    }
    assert!(header.contains("#define ACDEP_ABI_VERSION "));
    assert!(
        !header.contains("fmi"),
        "the FMI exports do not belong in acdep.h"
    );
}
