//! Compiling a model's C kernels into one static library with `cc`.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::manifest::Manifest;
use crate::Error;

/// Optimisation level of the kernels (override: env `MPC_KERNEL_OPT_LEVEL`).
///
/// Measured with gcc 12 on the 14 kernels of each model, 2 parallel jobs (min of 3 builds),
/// and a C driver timing each kernel (min of 15 x 20 000 calls); machine shared, load ~5,
/// so kernel times are +-20 %:
///
/// | model          | flag | compile | dyn_jac | hess   | con_jac | cost_grad |
/// |----------------|------|---------|---------|--------|---------|-----------|
/// | canal_bench_v1 | -O1  | 1.8 s   | 177 ns  | 500-710 ns | 103 ns | 100 ns |
/// | canal_bench_v1 | -O2  | 3.2 s   | 176 ns  | 640-700 ns | 85 ns  | 100 ns |
/// | canal_bench_v1 | -O3  | 3.3 s   | 178 ns  | 500-890 ns | 86 ns  | 100 ns |
/// | ra_mpcc        | -O1  | 2.6 s   | 176 ns  | 803 ns | 281 ns  | 241 ns    |
/// | ra_mpcc        | -O2  | 4.8 s   | 176 ns  | 774 ns | 241 ns  | 235 ns    |
/// | ra_mpcc        | -O3  | 3.8 s   | 177 ns  | 765 ns | 241 ns  | 235 ns    |
///
/// -O2 and -O3 run alike and beat -O1 on the constraint Jacobians (~15 %); -O1 compiles
/// ~1.6x faster but only matters on a model edit (a few seconds). -O2 it is.
pub const DEFAULT_OPT_LEVEL: &str = "2";

/// Environment variable overriding [`DEFAULT_OPT_LEVEL`].
pub const OPT_LEVEL_ENV: &str = "MPC_KERNEL_OPT_LEVEL";

/// How to invoke the C compiler.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CompileOptions {
    /// Target triple.
    pub target: String,
    /// Host triple.
    pub host: String,
    /// `-O` level (`"0"`, `"1"`, `"2"`, `"3"`, `"s"`).
    pub opt_level: String,
    /// Whether `cc` prints `cargo:` metadata and warnings (true inside a build script).
    pub cargo_metadata: bool,
}

impl CompileOptions {
    /// Options of the running build script (`TARGET`, `HOST` set by cargo). The kernels are
    /// always optimised: a debug build should not make the solver 10x slower.
    pub fn from_build_script_env() -> Result<Self, Error> {
        let var = |k: &str| std::env::var(k).map_err(|_| Error::Env { var: k.to_string() });
        Ok(Self {
            target: var("TARGET")?,
            host: var("HOST")?,
            opt_level: std::env::var(OPT_LEVEL_ENV).unwrap_or_else(|_| DEFAULT_OPT_LEVEL.to_string()),
            cargo_metadata: true,
        })
    }

    /// Options for compiling on the host outside a build script (tests, tools): asks
    /// `rustc -vV` (or `$RUSTC`) for the host triple.
    pub fn host() -> Result<Self, Error> {
        let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".to_string());
        let out = Command::new(&rustc).arg("-vV").output().map_err(|e| Error::Compile {
            model: String::new(),
            message: format!("cannot run `{rustc} -vV` to find the host triple: {e}"),
        })?;
        let text = String::from_utf8_lossy(&out.stdout);
        let host = text
            .lines()
            .find_map(|l| l.strip_prefix("host: "))
            .ok_or_else(|| Error::Compile { model: String::new(), message: format!("no `host:` line in `{rustc} -vV`") })?
            .trim()
            .to_string();
        Ok(Self { target: host.clone(), host, opt_level: DEFAULT_OPT_LEVEL.to_string(), cargo_metadata: false })
    }

    /// The stamp recorded next to a compiled library; a different stamp forces a recompile.
    pub fn stamp(&self, input_hash: &str) -> String {
        format!("input_hash={input_hash}\ntarget={}\nopt_level={}\n", self.target, self.opt_level)
    }
}

/// Name of the static library of model `name` (`lib<name>_kernels.a`).
pub fn library_name(name: &str) -> String {
    format!("{name}_kernels")
}

/// The stamp file of a compiled model directory.
pub fn stamp_path(dir: &Path) -> PathBuf {
    dir.join(".compiled")
}

/// Compiles every C file of `manifest` (in `dir`) into `dir/lib<name>_kernels.a`, one
/// translation unit per function so `cc` builds them in parallel; then writes the stamp.
pub fn compile_model(manifest: &Manifest, dir: &Path, opts: &CompileOptions) -> Result<PathBuf, Error> {
    let stamp = stamp_path(dir);
    let _ = std::fs::remove_file(&stamp);
    let mut build = cc::Build::new();
    build
        .target(&opts.target)
        .host(&opts.host)
        .opt_level_str(&opts.opt_level)
        .debug(false)
        .out_dir(dir)
        // Link lines come from `link_directives`, also when compiling is skipped.
        .cargo_metadata(false)
        .cargo_warnings(opts.cargo_metadata)
        .warnings(true)
        .extra_warnings(true);
    let compiler = build.try_get_compiler().map_err(|e| Error::Compile { model: manifest.name.clone(), message: e.to_string() })?;
    if compiler.is_like_gnu() || compiler.is_like_clang() {
        // CasADi's fixed signature passes iw/w/mem even to functions that need no work.
        build.flag("-Wno-unused-parameter");
    }
    for f in manifest.functions.values() {
        build.file(dir.join(&f.file));
    }
    let lib = library_name(&manifest.name);
    build.try_compile(&lib).map_err(|e| Error::Compile { model: manifest.name.clone(), message: e.to_string() })?;
    std::fs::write(&stamp, opts.stamp(&manifest.input_hash)).map_err(|source| Error::Io { path: stamp.clone(), source })?;
    Ok(dir.join(format!("lib{lib}.a")))
}

/// Whether `dir` holds a library compiled from `input_hash` with `opts`.
pub fn is_compiled(dir: &Path, name: &str, input_hash: &str, opts: &CompileOptions) -> bool {
    let lib = dir.join(format!("lib{}.a", library_name(name)));
    lib.is_file() && std::fs::read_to_string(stamp_path(dir)).is_ok_and(|s| s == opts.stamp(input_hash))
}
