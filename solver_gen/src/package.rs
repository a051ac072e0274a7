//! The `codegen` Python package, embedded in this crate so that a build script finds it without
//! this repository: [`CodegenPackage::embedded`] holds the files that generation reads
//! ([`GENERATION_FILES`], the same list as `GENERATION_FILES` in `codegen/generate.py`), and
//! [`CodegenPackage::install`] writes them into the build's `OUT_DIR` for `python -m codegen`.
//!
//! Only these files enter a model's input hash, on both sides: editing `codegen/tests/`,
//! `codegen/README.md` or the IPOPT reference (`codegen/ipopt.py`, not used by generation)
//! regenerates nothing. An edit of one of them recompiles this crate (cargo tracks
//! `include_bytes!` inputs), which reruns every build script, which regenerates every model.

use std::path::{Path, PathBuf};

use crate::Error;

/// The files of the `codegen` package that `python -m codegen generate` reads, by name.
pub const GENERATION_FILES: [&str; 6] = ["__init__.py", "__main__.py", "errors.py", "generate.py", "loader.py", "ocp.py"];

const EMBEDDED: [&[u8]; 6] = [
    include_bytes!("../../codegen/__init__.py"),
    include_bytes!("../../codegen/__main__.py"),
    include_bytes!("../../codegen/errors.py"),
    include_bytes!("../../codegen/generate.py"),
    include_bytes!("../../codegen/loader.py"),
    include_bytes!("../../codegen/ocp.py"),
];

/// The contents of the generation files of a `codegen` package.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CodegenPackage {
    /// `(file name, contents)`, in the order of [`GENERATION_FILES`].
    files: Vec<(&'static str, Vec<u8>)>,
}

impl CodegenPackage {
    /// The package as it was when this crate was compiled.
    pub fn embedded() -> Self {
        Self { files: GENERATION_FILES.iter().zip(EMBEDDED).map(|(n, c)| (*n, c.to_vec())).collect() }
    }

    /// The package in the directory `codegen_dir` (a checkout's `codegen/`, e.g. an edited copy
    /// in a test); reads the [`GENERATION_FILES`] only.
    pub fn from_dir(codegen_dir: &Path) -> Result<Self, Error> {
        let mut files = Vec::new();
        for name in GENERATION_FILES {
            let path = codegen_dir.join(name);
            let text = std::fs::read(&path).map_err(|source| Error::Io { path, source })?;
            files.push((name, text));
        }
        Ok(Self { files })
    }

    /// `(file name, contents)` of every generation file, in the order of [`GENERATION_FILES`].
    pub fn files(&self) -> impl Iterator<Item = (&str, &[u8])> {
        self.files.iter().map(|(n, c)| (*n, c.as_slice()))
    }

    /// Writes the package to `root/codegen/` (files whose contents are already there are left
    /// untouched) and returns `root`, the directory to put on `PYTHONPATH`. Other files in
    /// `root/codegen/` are removed, so the installed package is exactly this one.
    pub fn install(&self, root: &Path) -> Result<PathBuf, Error> {
        let dir = root.join("codegen");
        std::fs::create_dir_all(&dir).map_err(|source| Error::Io { path: dir.clone(), source })?;
        for (name, contents) in &self.files {
            let path = dir.join(name);
            if std::fs::read(&path).ok().as_deref() != Some(contents.as_slice()) {
                // Write-then-rename: a concurrent build script never imports a half-written file.
                let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
                std::fs::write(&tmp, contents).map_err(|source| Error::Io { path: tmp.clone(), source })?;
                std::fs::rename(&tmp, &path).map_err(|source| Error::Io { path: path.clone(), source })?;
            }
        }
        for entry in std::fs::read_dir(&dir).map_err(|source| Error::Io { path: dir.clone(), source })? {
            let entry = entry.map_err(|source| Error::Io { path: dir.clone(), source })?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if entry.path().is_file() && !name.starts_with('.') && !GENERATION_FILES.contains(&name.as_str()) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
        Ok(root.to_path_buf())
    }
}
