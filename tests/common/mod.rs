//! Helpers shared by the `codegen_*` integration tests: a seeded PRNG, a temp copy of the
//! model tree, the Python/venv location of the build, and the finite-difference checker.
#![allow(dead_code)]

pub mod fd;

use std::path::{Path, PathBuf};

/// Seeded random test points: the project's one generator ([`canal_sim::rng::SimRng`]) with
/// a vector helper.
pub struct Rng(canal_sim::rng::SimRng);

impl Rng {
    /// A generator with a fixed seed.
    pub fn new(seed: u64) -> Self {
        Rng(canal_sim::rng::SimRng::new(seed))
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0.uniform(lo, hi)
    }

    /// `n` values uniform in `[lo, hi)`.
    pub fn vec(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }
}

/// The repository root (where `models/` and `codegen/` live).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The private venv the build script bootstraps (`<target>/codegen-venv`), reused by tests.
pub fn venv_dir() -> PathBuf {
    let tmp = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    solver_gen::python::target_dir_of(&tmp).join("codegen-venv")
}

/// The build script's output directory (manifests of the compiled-in models).
pub fn build_out_dir() -> PathBuf {
    PathBuf::from(env!("OUT_DIR"))
}

/// Copies `models/` and `codegen/` of the repository into `dst` (without `__pycache__`), so
/// tests can edit models without touching the tree.
pub fn copy_model_tree(dst: &Path) {
    for dir in ["models", "codegen"] {
        copy_dir(&repo_root().join(dir), &dst.join(dir));
    }
}

fn copy_dir(src: &Path, dst: &Path) {
    std::fs::create_dir_all(dst).expect("create dir");
    for entry in std::fs::read_dir(src).expect("read dir") {
        let entry = entry.expect("dir entry");
        let (path, name) = (entry.path(), entry.file_name());
        if path.is_dir() {
            if name != "__pycache__" && !name.to_string_lossy().starts_with('.') {
                copy_dir(&path, &dst.join(&name));
            }
        } else if !name.to_string_lossy().ends_with(".pyc") {
            std::fs::copy(&path, dst.join(&name)).expect("copy file");
        }
    }
}

/// Generation config for `models` (file stems) of a copied tree at `root`.
pub fn config(root: &Path, models: &[&str], compile: bool) -> solver_gen::Config {
    solver_gen::Config {
        codegen: solver_gen::CodegenPackage::from_dir(&root.join("codegen")).expect("codegen package of the copy"),
        models: models.iter().map(|m| root.join("models").join(format!("{m}.py"))).collect(),
        out_dir: root.join("out"),
        venv_dir: venv_dir(),
        compile: compile.then(|| solver_gen::CompileOptions::host().expect("host triple")),
    }
}
