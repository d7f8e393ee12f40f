//! Writes the `.fmu` archives: a deflate-compressed zip with forward-slash paths holding
//! `modelDescription.xml`, the shared library as `binaries/<platform>/acdep.so`, the case as
//! `resources/case.toml` and `documentation/index.html`.

use super::model_description::{self, MODEL_IDENTIFIER};
use crate::config::{Case, CaseConfig};
use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Which standard an FMU follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    /// FMI 2.0 co-simulation (`binaries/linux64/`).
    Fmi2,
    /// FMI 3.0 co-simulation (`binaries/x86_64-linux/`).
    Fmi3,
}

impl FmiVersion {
    /// The platform folder of the binary inside the FMU (FMI 2.0.4 section 2.3; FMI 3.0 section 2.5.1.1).
    pub fn platform_dir(self) -> &'static str {
        match self {
            FmiVersion::Fmi2 => "linux64",
            FmiVersion::Fmi3 => "x86_64-linux",
        }
    }

    /// The file name `acdep fmu` gives this FMU.
    pub fn file_name(self) -> &'static str {
        match self {
            FmiVersion::Fmi2 => "acdep-fmi2.fmu",
            FmiVersion::Fmi3 => "acdep-fmi3.fmu",
        }
    }
}

/// The documentation page template (`fmu/documentation.html`); `{{...}}` fields are filled in.
const DOCUMENTATION_TEMPLATE: &str = include_str!("../../fmu/documentation.html");

fn io(e: impl std::fmt::Display, path: &Path) -> Error {
    Error::Io(format!("cannot write {}: {e}", path.display()))
}

/// The documentation page of an FMU for `config`.
pub fn documentation(version: FmiVersion, config: &CaseConfig, case_text: &str) -> String {
    DOCUMENTATION_TEMPLATE
        .replace("{{VERSION}}", crate::VERSION)
        .replace(
            "{{FMI}}",
            match version {
                FmiVersion::Fmi2 => "2.0",
                FmiVersion::Fmi3 => "3.0",
            },
        )
        .replace("{{PARTICLES}}", &config.particles.len().to_string())
        .replace(
            "{{VARIABLES}}",
            &model_description::variables_html(config, version == FmiVersion::Fmi3),
        )
        .replace("{{CASE}}", &model_description::xml_escape(case_text))
}

/// Writes one FMU for `config` to `path`, with `library` (the bytes of `libacdep.so`) as its
/// binary. The case is validated first.
pub fn write_fmu(
    path: &Path,
    version: FmiVersion,
    config: &CaseConfig,
    library: &[u8],
) -> Result<()> {
    Case::new(config.clone())?;
    let case_text = config.to_toml_string();
    let description = match version {
        FmiVersion::Fmi2 => model_description::fmi2(config, &case_text),
        FmiVersion::Fmi3 => model_description::fmi3(config, &case_text),
    };
    let file = std::fs::File::create(path).map_err(|e| io(e, path))?;
    let mut zip = zip::ZipWriter::new(file);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    let binary = format!("binaries/{}/{MODEL_IDENTIFIER}.so", version.platform_dir());
    let docs = documentation(version, config, &case_text);
    let entries: [(&str, &[u8]); 4] = [
        ("modelDescription.xml", description.as_bytes()),
        (&binary, library),
        ("resources/case.toml", case_text.as_bytes()),
        ("documentation/index.html", docs.as_bytes()),
    ];
    // Folders are written as entries too: some importers expect them.
    for dir in [
        "binaries/".to_string(),
        format!("binaries/{}/", version.platform_dir()),
        "resources/".into(),
        "documentation/".into(),
    ] {
        zip.add_directory(dir, options).map_err(|e| io(e, path))?;
    }
    for (name, bytes) in entries {
        let opts = if name.ends_with(".so") {
            options.unix_permissions(0o755)
        } else {
            options
        };
        zip.start_file(name, opts).map_err(|e| io(e, path))?;
        zip.write_all(bytes).map_err(|e| io(e, path))?;
    }
    zip.finish().map_err(|e| io(e, path))?;
    Ok(())
}

/// Writes `out_dir/acdep-fmi2.fmu` and `out_dir/acdep-fmi3.fmu` for `config`.
pub fn write_both(out_dir: &Path, config: &CaseConfig, library: &[u8]) -> Result<[PathBuf; 2]> {
    std::fs::create_dir_all(out_dir).map_err(|e| io(e, out_dir))?;
    let mut paths = [PathBuf::new(), PathBuf::new()];
    for (slot, version) in paths.iter_mut().zip([FmiVersion::Fmi2, FmiVersion::Fmi3]) {
        *slot = out_dir.join(version.file_name());
        write_fmu(slot, version, config, library)?;
    }
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_fmu_holds_the_four_parts_deflated_with_forward_slashes() {
        let dir = std::env::temp_dir().join(format!("acdep-package-{}", std::process::id()));
        let config = CaseConfig::default_case();
        let [fmi2, fmi3] = write_both(&dir, &config, b"not a real library").unwrap();
        for (path, platform) in [(fmi2, "linux64"), (fmi3, "x86_64-linux")] {
            let mut archive = zip::ZipArchive::new(std::fs::File::open(&path).unwrap()).unwrap();
            let names: Vec<String> = archive
                .file_names()
                .map(|n| n.unwrap().to_string())
                .collect();
            for want in [
                "modelDescription.xml".to_string(),
                format!("binaries/{platform}/acdep.so"),
                "resources/case.toml".into(),
                "documentation/index.html".into(),
            ] {
                assert!(names.contains(&want), "{want} missing in {names:?}");
            }
            assert!(names.iter().all(|n| !n.contains('\\')));
            let entry = archive.by_name("modelDescription.xml").unwrap();
            assert_eq!(entry.compression(), zip::CompressionMethod::Deflated);
        }
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn an_invalid_case_is_refused_before_anything_is_written() {
        let mut config = CaseConfig::default_case();
        config.particles[0].radius = -1.0;
        let path = std::env::temp_dir().join(format!("acdep-bad-{}.fmu", std::process::id()));
        assert!(write_fmu(&path, FmiVersion::Fmi2, &config, b"").is_err());
        assert!(!path.exists());
    }
}
