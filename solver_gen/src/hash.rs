//! The input hash recorded in `manifest.json`, recomputed here with exactly the recipe of
//! `codegen/generate.py::input_hash`, so an unchanged model is recognised without Python:
//!
//! ```text
//! sha256( "casadi=<version>\n"
//!         for f in sorted(source_files):  "models/<f relative to models_root>\0<sha256 hex of f>\n"
//!         for f in sorted(GENERATION_FILES): "codegen/<f>\0<sha256 hex of f>\n" )
//! ```
//!
//! `models_root` is the directory of the model file; `GENERATION_FILES` are the package files
//! generation reads ([`crate::package::GENERATION_FILES`]), sorted by name as Python does (byte
//! order). Tests, READMEs and the IPOPT reference of the package are not part of it.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::package::CodegenPackage;
use crate::Error;

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io { path: path.to_path_buf(), source }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn file_sha(path: &Path) -> Result<String, Error> {
    Ok(hex(&Sha256::digest(std::fs::read(path).map_err(io(path))?)))
}

/// Python `sorted()` order of path strings (byte order of their UTF-8 text).
fn sort_as_strings(paths: &mut [PathBuf]) {
    paths.sort_by(|a, b| a.to_string_lossy().as_bytes().cmp(b.to_string_lossy().as_bytes()));
}

/// Label of `path` relative to `root` with `/` separators (Python `os.path.relpath`).
fn relative_label(path: &Path, root: &Path) -> String {
    let rel = path.strip_prefix(root).unwrap_or(path);
    rel.components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect::<Vec<_>>().join("/")
}

/// The input hash of a model whose file lies in `models_root`, with `source_files` as
/// recorded in its manifest, the generation files of `package` and CasADi `casadi_version`.
pub fn input_hash(source_files: &[PathBuf], models_root: &Path, package: &CodegenPackage, casadi_version: &str) -> Result<String, Error> {
    let mut h = Sha256::new();
    h.update(format!("casadi={casadi_version}\n"));
    let mut sources = source_files.to_vec();
    sort_as_strings(&mut sources);
    for f in &sources {
        h.update(format!("models/{}\0{}\n", relative_label(f, models_root), file_sha(f)?));
    }
    let mut files: Vec<(&str, &[u8])> = package.files().collect();
    files.sort_by(|a, b| a.0.as_bytes().cmp(b.0.as_bytes()));
    for (name, contents) in files {
        h.update(format!("codegen/{name}\0{}\n", hex(&Sha256::digest(contents))));
    }
    Ok(hex(&h.finalize()))
}
