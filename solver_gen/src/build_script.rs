//! The build-script front end: a few lines in any crate's `build.rs` generate that crate's
//! solvers into its own `OUT_DIR`, so a model's solver is compiled only into the crates that
//! use it.
//!
//! ```no_run
//! // build.rs
//! fn main() {
//!     solver_gen::Builder::new("../models").model("ra_mpcc").model("tracking_nmpc").build();
//! }
//! ```
//! and in the crate: `pub mod solvers { include!(concat!(env!("OUT_DIR"), "/solvers.rs")); }`.

use std::path::{Path, PathBuf};

use crate::{compile, discover_models, generate, link_directives, python, CompileOptions, Config, Error, Generated};

/// Which models a build script generates, and from where.
#[derive(Debug, Clone)]
pub struct Builder {
    models_dir: PathBuf,
    models: Vec<String>,
}

impl Builder {
    /// Generates models from `models_dir` (relative paths are relative to the crate's manifest
    /// directory, as cargo runs build scripts there). Without [`Builder::model`] every model of
    /// the folder is generated.
    pub fn new(models_dir: impl AsRef<Path>) -> Self {
        Self { models_dir: models_dir.as_ref().to_path_buf(), models: Vec::new() }
    }

    /// Adds the model `models_dir/<name>.py`.
    pub fn model(mut self, name: &str) -> Self {
        self.models.push(name.to_string());
        self
    }

    /// Runs inside a build script: generates, prints the `cargo:` directives (every input as
    /// `rerun-if-changed`, the link lines), and on error prints it and exits with status 1 so
    /// cargo shows the model file and line first.
    pub fn build(self) {
        if let Err(e) = self.try_build() {
            // A build script reports failure through its exit status; cargo prints stderr.
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }

    /// [`Builder::build`] returning the error instead of exiting.
    pub fn try_build(self) -> Result<Generated, Error> {
        let env = |k: &str| std::env::var_os(k).map(PathBuf::from).ok_or(Error::Env { var: k.to_string() });
        let manifest_dir = env("CARGO_MANIFEST_DIR")?;
        let out_dir = env("OUT_DIR")?;
        let models_dir = manifest_dir.join(&self.models_dir);
        let models = self.model_files(&models_dir)?;
        let codegen_root = codegen_root();
        // Once one rerun-if-changed is printed cargo watches nothing else, so list every input:
        // the selected model files, the shared helpers they may import, the codegen package.
        for path in watched_paths(&models, &models_dir, &codegen_root)? {
            println!("cargo:rerun-if-changed={}", path.display());
        }
        println!("cargo:rerun-if-changed=build.rs");
        println!("cargo:rerun-if-env-changed={}", python::PYTHON_ENV);
        println!("cargo:rerun-if-env-changed={}", compile::OPT_LEVEL_ENV);
        let config = Config {
            models,
            venv_dir: python::target_dir_of(&out_dir).join("codegen-venv"),
            compile: Some(CompileOptions::from_build_script_env()?),
            out_dir,
            repo_root: codegen_root,
        };
        let generated = generate(&config, &mut |line| {
            // Only the bootstrap messages are worth a warning; per-model progress is noise.
            if !line.starts_with("model ") {
                println!("cargo:warning={line}");
            }
        })?;
        for line in link_directives(&generated) {
            println!("{line}");
        }
        Ok(generated)
    }

    fn model_files(&self, models_dir: &Path) -> Result<Vec<PathBuf>, Error> {
        if self.models.is_empty() {
            return discover_models(models_dir);
        }
        self.models
            .iter()
            .map(|name| {
                let path = models_dir.join(format!("{name}.py"));
                if path.is_file() {
                    Ok(path)
                } else {
                    Err(Error::Io { path, source: std::io::Error::new(std::io::ErrorKind::NotFound, "model file not found") })
                }
            })
            .collect()
    }
}

/// The directory holding the `codegen` Python package (this repository's root).
pub fn codegen_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")))
}

/// Every path whose change must rerun a build script generating `models`: the model files,
/// the helper package `models_dir/common` and the `codegen` package (files and directories,
/// so new files are noticed; no `__pycache__`). Sorted.
pub fn watched_paths(models: &[PathBuf], models_dir: &Path, codegen_root: &Path) -> Result<Vec<PathBuf>, Error> {
    let mut out: Vec<PathBuf> = models.to_vec();
    for dir in [models_dir.join("common"), codegen_root.join("codegen")] {
        if dir.is_dir() {
            crate::walk(&dir, &mut out, true)?;
        }
    }
    out.sort();
    Ok(out)
}
