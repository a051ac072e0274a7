//! Export of a generated solver as a self-contained C library for firmware (FORCES PRO style).
//!
//! [`export_model`] writes a folder that builds with nothing but a C compiler and `make`:
//!
//! ```text
//! <out>/<model>.h                 the one header (API, dimensions, index constants, rules)
//! <out>/lib/lib<model>_solver.a   mpc-runtime + kernel bindings + C ABI, no_std (Rust staticlib)
//! <out>/kernels/*.c               the CasADi kernels (compiled by the Makefile)
//! <out>/example.c, Makefile, README.md, manifest.json
//! ```
//!
//! The C API is not generated: it is `mpc_runtime::capi`, written once and compiled and
//! tested with the runtime. An export writes one small crate under
//! `<repo>/target/export/<model>/` (persistent target dir `<repo>/target/export/target`):
//! the model's Rust kernel bindings (from [`crate::bindings::render_solvers`], the code the
//! planner links, without its two `alloc` helpers) and one `mpc_runtime::export_c_api!`
//! call. It is built `#![no_std]` with `panic = "abort"`, fat LTO and no global allocator
//! (`mpc-runtime` without default features): the solver's memory is the caller's block.
//!
//! The archive cargo writes is then reduced with binutils to one relocatable object in which
//! only the `<model>_*` symbols are global (`ld -r`, `objcopy --keep-global-symbol`): two
//! exported libraries link into one program. The tools are `$LD`, `$OBJCOPY`, `$AR` or
//! `ld`, `objcopy`, `ar` on the `PATH`.
//!
//! The memory requirement is a function of the dimensions (`<model>_memory_size()`, the
//! runtime's `memory_size`): nothing is measured. The exporter runs one tiny C program against
//! the library to write that number into the header (as `<MODEL>_MEMORY_SIZE`, for static
//! blocks) and to check that a creation in a block of that size works and uses no more.
//! The kernels' C symbols stay undefined in the `.a` and are resolved at link time from the
//! kernel objects the exported Makefile compiles.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use crate::manifest::Manifest;

const HEADER_TEMPLATE: &str = include_str!("../templates/export/header.h");
const MAKEFILE_TEMPLATE: &str = include_str!("../templates/export/Makefile");
const README_TEMPLATE: &str = include_str!("../templates/export/README.md");
const EXAMPLE_GENERIC_TEMPLATE: &str = include_str!("../templates/export/example_generic.c");

/// Marker file identifying a folder written by [`export_model`] (so re-exports may clean it).
pub const MARKER_FILE: &str = ".mpc-export";

/// System libraries a program links after the two archives: libm for the CasADi kernels.
/// The solver library itself needs only `memcpy`-class functions and `abort` from the C
/// library (no `std`, no allocator, no threads).
pub const NATIVE_LIBS: &str = "-lm";

/// What to export and where.
#[derive(Debug, Clone)]
pub struct ExportRequest {
    /// Model name (`canal_bench_v1`) or display name (`canal-bench-v1`).
    pub model: String,
    /// Where the build script put `<name>/manifest.json` and the C kernels (the root
    /// crate's `OUT_DIR`, exported to the binary as `MPC_GENERATED_DIR`).
    pub generated_dir: PathBuf,
    /// The `mpc-runtime` crate directory (`<repo>/runtime`).
    pub runtime_dir: PathBuf,
    /// Output folder (created; an earlier export there is replaced, any other non-empty
    /// folder is refused).
    pub out_dir: PathBuf,
    /// The cargo executable used for the nested staticlib build.
    pub cargo: PathBuf,
    /// Workspace and target dir of the nested build; `None`: `<runtime_dir>/../target/export`.
    pub build_dir: Option<PathBuf>,
    /// C compiler for the memory measurement; `None`: `$CC`, else `cc`.
    pub c_compiler: Option<PathBuf>,
    /// The application's `example.c` (a template with the same `{{...}}` placeholders as the
    /// exporter's own files) and one line saying what it does; `None`: the generic example,
    /// which solves with default parameters. The exporter knows no application: a caller
    /// that has a meaningful example for its model passes it here.
    pub example: Option<ExampleProgram>,
}

/// An application-provided `example.c` for an export.
#[derive(Debug, Clone)]
pub struct ExampleProgram {
    /// The C source, with `{{model}}`, `{{MODEL}}`, ... placeholders.
    pub template: String,
    /// What it does, for the README (e.g. "solves the first snapshot of ... and prints ...").
    pub description: String,
}

impl ExportRequest {
    /// A request with `cargo` from `$CARGO` (set when running under cargo) or `cargo` on the
    /// `PATH`, and default build dir and C compiler.
    pub fn new(
        model: impl Into<String>,
        generated_dir: impl Into<PathBuf>,
        runtime_dir: impl Into<PathBuf>,
        out_dir: impl Into<PathBuf>,
    ) -> Self {
        ExportRequest {
            model: model.into(),
            generated_dir: generated_dir.into(),
            runtime_dir: runtime_dir.into(),
            out_dir: out_dir.into(),
            cargo: std::env::var_os("CARGO").map_or_else(|| PathBuf::from("cargo"), PathBuf::from),
            build_dir: None,
            c_compiler: None,
            example: None,
        }
    }
}

/// What an export produced.
#[derive(Debug, Clone)]
pub struct ExportSummary {
    /// Model name (C prefix).
    pub model: String,
    /// Display name.
    pub display_name: String,
    /// The output folder.
    pub out_dir: PathBuf,
    /// `<out>/<model>.h`.
    pub header: PathBuf,
    /// `<out>/lib/lib<model>_solver.a`.
    pub solver_library: PathBuf,
    /// Size of the solver library in bytes.
    pub library_bytes: u64,
    /// Bytes of the solver memory block (`<MODEL>_MEMORY_SIZE`), enough at any alignment.
    pub memory_size: usize,
    /// Alignment the library aligns the block to (`<MODEL>_MEMORY_ALIGN`).
    pub memory_align: usize,
    /// System libraries to link after the two archives.
    pub native_libs: String,
    /// Every file written, relative to `out_dir`.
    pub files: Vec<PathBuf>,
    /// Wall time of the nested cargo builds [s].
    pub cargo_seconds: f64,
}

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// No generated model of that name.
    #[error("no generated model `{model}` in {generated_dir} (available: {available})")]
    UnknownModel {
        /// The name asked for.
        model: String,
        /// Where it was looked for.
        generated_dir: PathBuf,
        /// Names found there.
        available: String,
    },
    /// File system error.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory involved.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The manifest or the bindings could not be produced.
    #[error(transparent)]
    Generate(#[from] crate::Error),
    /// The output folder is not empty and was not written by an export.
    #[error("{path} is not empty and holds no {MARKER_FILE} marker; refusing to overwrite it")]
    OutDirInUse {
        /// The output folder.
        path: PathBuf,
    },
    /// An external command failed.
    #[error("{what} failed: `{command}`\n{output}")]
    Command {
        /// What was attempted.
        what: &'static str,
        /// The command line.
        command: String,
        /// Its output.
        output: String,
    },
    /// The measurement program printed something unexpected.
    #[error("memory measurement: {0}")]
    Measure(String),
    /// A model name cannot be turned into the C identifiers the header needs.
    #[error("model `{model}`: {message}")]
    Names {
        /// Model name.
        model: String,
        /// What collides.
        message: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ExportError + '_ {
    move |source| ExportError::Io { path: path.to_path_buf(), source }
}

fn write(path: &Path, text: &str) -> Result<(), ExportError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
    }
    std::fs::write(path, text).map_err(io(path))
}

/// Writes unless unchanged, so cargo's fingerprints (mtimes) stay valid between exports.
fn write_if_changed(path: &Path, text: &str) -> Result<(), ExportError> {
    if std::fs::read_to_string(path).is_ok_and(|old| old == text) {
        return Ok(());
    }
    write(path, text)
}

/// Finds the generated model by name or display name.
pub fn resolve_model(generated_dir: &Path, model: &str) -> Result<(PathBuf, Manifest), ExportError> {
    let direct = generated_dir.join(model).join("manifest.json");
    if crate::manifest::is_identifier(model) && direct.is_file() {
        return Ok((generated_dir.join(model), Manifest::load(&direct)?));
    }
    let mut available = Vec::new();
    if let Ok(entries) = std::fs::read_dir(generated_dir) {
        for entry in entries.flatten() {
            let path = entry.path().join("manifest.json");
            if let Ok(m) = Manifest::load(&path) {
                if m.name == model || m.display_name == model {
                    return Ok((entry.path(), m));
                }
                available.push(format!("{} ({})", m.name, m.display_name));
            }
        }
    }
    available.sort();
    Err(ExportError::UnknownModel {
        model: model.to_string(),
        generated_dir: generated_dir.to_path_buf(),
        available: if available.is_empty() { "none".into() } else { available.join(", ") },
    })
}

/// Upper-case C identifier part for a model name (`ellipse[obs=0]` -> `ELLIPSE_OBS_0`).
fn c_upper(name: &str) -> String {
    let mut s = String::new();
    for c in name.chars() {
        if c.is_ascii_alphanumeric() {
            s.push(c.to_ascii_uppercase());
        } else if !s.ends_with('_') {
            s.push('_');
        }
    }
    let s = s.trim_matches('_').to_string();
    if s.is_empty() {
        "_".into()
    } else {
        s
    }
}

/// A C double literal that round-trips (`{:?}` is the shortest exact form).
fn c_double(v: f64) -> String {
    if v.is_infinite() {
        return if v > 0.0 { "INFINITY".into() } else { "-INFINITY".into() };
    }
    let s = format!("{v:?}");
    if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

/// One `#define` line with a trailing comment, aligned.
fn define(name: &str, value: &str, comment: &str) -> String {
    let head = format!("#define {name} {value}");
    if comment.is_empty() {
        head
    } else {
        format!("{head:<48} /* {} */", comment.replace("*/", "* /"))
    }
}

fn dim_defines(upper: &str, m: &Manifest) -> String {
    let d = m.dims;
    let lines = [
        ("NX", d.nx.to_string(), "states"),
        ("NU", d.nu.to_string(), "inputs"),
        ("NP", d.np.to_string(), "parameters per stage"),
        ("NH", d.nh.to_string(), "rows of the stage constraint h, stages 0..N-1"),
        ("NH_E", d.nh_e.to_string(), "rows of the terminal constraint h_N, stage N"),
        ("N", m.horizon.to_string(), "horizon: intervals, stages 0..N"),
        ("TAU", c_double(m.tau), "interval length [s]"),
    ];
    lines.iter().map(|(k, v, c)| define(&format!("{upper}_{k}"), v, c) + "\n").collect()
}

struct Names {
    states: String,
    inputs: String,
    params: String,
    rows: String,
}

fn header_names(m: &Manifest) -> Result<Names, ExportError> {
    let upper = m.name.to_ascii_uppercase();
    let mut seen = std::collections::BTreeSet::new();
    let mut claim = |ident: String| -> Result<String, ExportError> {
        if seen.insert(ident.clone()) {
            Ok(ident)
        } else {
            Err(ExportError::Names { model: m.name.clone(), message: format!("two names map to the C constant `{ident}`") })
        }
    };
    let mut states = String::new();
    for (i, v) in m.states.iter().enumerate() {
        let id = claim(format!("{upper}_X_{}", c_upper(&v.name)))?;
        states += &define(&id, &i.to_string(), &format!("{}: {}", v.name, v.description));
        states.push('\n');
    }
    let mut inputs = String::new();
    for (i, v) in m.controls.iter().enumerate() {
        let id = claim(format!("{upper}_U_{}", c_upper(&v.name)))?;
        inputs += &define(&id, &i.to_string(), &format!("{}: {}", v.name, v.description));
        inputs.push('\n');
    }
    let mut params_sorted = m.parameters.clone();
    params_sorted.sort_by_key(|p| p.offset);
    let mut params = String::new();
    for p in &params_sorted {
        let id = claim(format!("{upper}_P_{}", c_upper(&p.name)))?;
        let size_id = claim(format!("{id}_SIZE"))?;
        let defaults: Vec<String> = p.default.iter().map(|v| c_double(*v)).collect();
        let default = if defaults.len() == 1 { defaults[0].clone() } else { format!("{{{}}}", defaults.join(", ")) };
        params += &define(&id, &p.offset.to_string(), &format!("{}; default {default}", p.description));
        params.push('\n');
        params += &define(&size_id, &p.size.to_string(), "");
        params.push('\n');
    }
    let bound = |v: Option<f64>, inf: &str| v.map_or(inf.to_string(), c_double);
    let mut rows = String::new();
    for (title, list) in [("h (stages 0..N-1)", &m.stage_constraints), ("h_N (stage N)", &m.terminal_constraints)] {
        rows += &format!(" * {title}, row: name  [lb, ub]  stages\n");
        for (i, c) in list.iter().enumerate() {
            let soft = c.soft.map_or(String::new(), |s| format!("  soft l1={} l2={}", c_double(s.l1), c_double(s.l2)));
            rows += &format!(
                " *   {i:>3}: {}  [{}, {}]  {}..{}{soft}\n",
                c.name.replace("*/", "* /"),
                bound(c.lb, "-inf"),
                bound(c.ub, "inf"),
                c.first_stage,
                c.last_stage
            );
        }
    }
    Ok(Names { states, inputs, params, rows: rows.trim_end().to_string() })
}

fn fill(template: &str, vars: &[(&str, String)]) -> String {
    let mut s = template.to_string();
    for (k, v) in vars {
        s = s.replace(&format!("{{{{{k}}}}}"), v);
    }
    s
}

fn command_line(cmd: &Command) -> String {
    let mut s = cmd.get_program().to_string_lossy().into_owned();
    for a in cmd.get_args() {
        s.push(' ');
        s.push_str(&a.to_string_lossy());
    }
    s
}

fn run(what: &'static str, cmd: &mut Command) -> Result<String, ExportError> {
    let line = command_line(cmd);
    let out = cmd.output().map_err(|e| ExportError::Command { what, command: line.clone(), output: e.to_string() })?;
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    if out.status.success() {
        Ok(text)
    } else {
        Err(ExportError::Command { what, command: line, output: text })
    }
}

/// The nested workspace of one model: a single `no_std` staticlib crate.
struct Workspace {
    root: PathBuf,
    target: PathBuf,
    pkg: String,
}

fn toml_path(p: &Path) -> String {
    p.display().to_string().replace('\\', "\\\\").replace('"', "\\\"")
}

/// The model's bindings without the items that need `alloc` (the registry `all_models`
/// and `Params::to_vec`): the firmware library has no allocator. Also without the
/// `stage_kernels` override, so the library carries the general interior-point iteration
/// only: the copy compiled for the model's sizes is faster but adds its code (the linked
/// example grew from 451 176 to 678 504 bytes, past the 500 KB a firmware image may take
/// here), and the results are the same bit for bit. Edited on the syntax tree, so the rest is
/// exactly the code the planner links.
fn no_alloc_bindings(m: &Manifest) -> Result<String, ExportError> {
    let text = crate::bindings::render_solvers(std::slice::from_ref(m))?;
    let mut file: syn::File = syn::parse_str(&text)
        .map_err(|e| ExportError::Names { model: m.name.clone(), message: format!("generated bindings do not parse: {e}") })?;
    file.items.retain(|item| !matches!(item, syn::Item::Fn(f) if f.sig.ident == "all_models"));
    for item in &mut file.items {
        let syn::Item::Mod(module) = item else { continue };
        let Some((_, items)) = &mut module.content else { continue };
        for item in items.iter_mut() {
            if let syn::Item::Impl(imp) = item {
                imp.items.retain(|i| !matches!(i, syn::ImplItem::Fn(f) if f.sig.ident == "to_vec" || f.sig.ident == "stage_kernels"));
            }
        }
    }
    Ok(format!("// @generated by solver_gen::export (no_std: without `all_models`, `Params::to_vec` and the sized QP iteration).\n{}", prettyplease::unparse(&file)))
}

/// The whole Rust source of an exported library: the kernels' bindings and one instantiation
/// of the runtime's C API (`mpc_runtime::export_c_api!`).
fn library_source(m: &Manifest) -> String {
    let name = &m.name;
    format!(
        "//! Static library of the exported `{name}` solver (generated by solver_gen::export; do\n\
         //! not edit, export again). The C API is `mpc_runtime::capi`, instantiated here.\n\
         #![no_std]\n\n\
         #[allow(dead_code, missing_docs, clippy::all)]\n\
         mod solvers {{\n    include!(\"solvers.rs\");\n}}\n\n\
         use solvers::{name} as model;\n\n\
         mpc_runtime::export_c_api! {{\n    prefix: \"{name}\",\n    kernels: model::Kernels,\n    info: model::INFO,\n    new: model::Kernels::new,\n}}\n\n\
         /// Unreachable by design (no panic is reachable from the C API); if it ever were, the\n\
         /// firmware's `abort()` ends the program: nothing unwinds into C.\n\
         #[panic_handler]\n\
         fn panic(_: &core::panic::PanicInfo<'_>) -> ! {{\n\
         \x20   extern \"C\" {{\n        fn abort() -> !;\n    }}\n\
         \x20   // SAFETY: the C library's abort takes no arguments and does not return.\n\
         \x20   unsafe {{ abort() }}\n}}\n"
    )
}

fn write_workspace(m: &Manifest, ws: &Workspace, runtime_dir: &Path) -> Result<(), ExportError> {
    let runtime = runtime_dir.canonicalize().map_err(io(runtime_dir))?;
    // Same dependency versions as the repository (and no registry lookup).
    let lock = ws.root.join("Cargo.lock");
    let repo_lock = runtime.parent().map(|r| r.join("Cargo.lock"));
    if !lock.exists() {
        if let Some(src) = repo_lock.filter(|p| p.is_file()) {
            std::fs::copy(&src, &lock).map_err(io(&src))?;
        }
    }
    write_if_changed(
        &ws.root.join("Cargo.toml"),
        &format!(
            "# Generated by solver_gen::export; rewritten by every export.\n\
             [package]\nname = \"{pkg}\"\nversion = \"0.1.0\"\nedition = \"2021\"\npublish = false\n\n\
             [lib]\npath = \"src/lib.rs\"\ncrate-type = [\"staticlib\"]\n\n\
             [dependencies]\n\
             # no_std, no allocator: only the C API feature\n\
             mpc-runtime = {{ path = \"{runtime}\", default-features = false, features = [\"capi\"] }}\n\n\
             [workspace]\n\n\
             [profile.release]\nopt-level = 3\ndebug = false\npanic = \"abort\"\nlto = true\ncodegen-units = 1\n",
            pkg = ws.pkg,
            runtime = toml_path(&runtime)
        ),
    )?;
    write_if_changed(&ws.root.join("src/solvers.rs"), &no_alloc_bindings(m)?)?;
    write_if_changed(&ws.root.join("src/lib.rs"), &library_source(m))
}

/// Builds the staticlib crate (cargo's output archive).
fn build_staticlib(ws: &Workspace, cargo: &Path) -> Result<PathBuf, ExportError> {
    let mut cmd = Command::new(cargo);
    cmd.arg("build")
        .arg("--release")
        .arg("--lib")
        .arg("--manifest-path")
        .arg(ws.root.join("Cargo.toml"))
        .arg("--target-dir")
        .arg(&ws.target)
        .env_remove("CARGO_TARGET_DIR")
        .env_remove("CARGO_BUILD_TARGET")
        // An empty RUSTFLAGS outranks every config file's `rustflags`: the library is built for
        // the target's baseline CPU (not for this machine's, which the repository's
        // `.cargo/config.toml` selects for host builds), whatever the caller's environment.
        .env("RUSTFLAGS", "")
        .env_remove("CARGO_ENCODED_RUSTFLAGS");
    run("building the solver static library", &mut cmd)?;
    Ok(ws.target.join("release").join(format!("lib{}.a", ws.pkg.replace('-', "_"))))
}

/// Turns cargo's archive into the shipped one: a single relocatable object holding the
/// model's code and only the parts of `core`/`compiler_builtins` it uses, in which every
/// symbol except `<model>_*` is local. Two exported libraries then link into one program
/// (without this, both would define the same `core` symbols).
fn finish_library(m: &Manifest, ws: &Workspace, built: &Path, out: &Path) -> Result<(), ExportError> {
    let tool = |var: &str, default: &str| std::env::var_os(var).map_or_else(|| PathBuf::from(default), PathBuf::from);
    let (ld, objcopy, ar) = (tool("LD", "ld"), tool("OBJCOPY", "objcopy"), tool("AR", "ar"));
    let scratch = ws.root.join("link");
    if scratch.exists() {
        std::fs::remove_dir_all(&scratch).map_err(io(&scratch))?;
    }
    std::fs::create_dir_all(&scratch).map_err(io(&scratch))?;
    // The crate's own object (fat LTO: one codegen unit) is the root; `ld -r` pulls from the
    // archive only the members it needs.
    run("unpacking the Rust archive", Command::new(&ar).arg("x").arg(built).current_dir(&scratch))?;
    let crate_prefix = format!("{}-", ws.pkg.replace('-', "_"));
    let mut roots: Vec<PathBuf> = std::fs::read_dir(&scratch)
        .map_err(io(&scratch))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.file_name().is_some_and(|f| f.to_string_lossy().starts_with(&crate_prefix)))
        .collect();
    roots.sort();
    if roots.is_empty() {
        return Err(ExportError::Measure(format!("no object of crate {} in {}", ws.pkg, built.display())));
    }
    let merged = scratch.join(format!("{}_solver.o", m.name));
    let mut cmd = Command::new(&ld);
    cmd.arg("-r").arg("-o").arg(&merged).args(&roots).arg(built);
    run("linking the solver object (ld -r)", &mut cmd)?;
    let mut cmd = Command::new(&objcopy);
    cmd.arg("--wildcard")
        .arg(format!("--keep-global-symbol={}_*", m.name))
        .arg("--strip-debug")
        // embedded LLVM bitcode of the prebuilt core: useless to a C linker
        .args(["--remove-section=.llvmbc", "--remove-section=.llvmcmd"])
        .arg(&merged);
    run("localising the Rust symbols (objcopy)", &mut cmd)?;
    if out.exists() {
        std::fs::remove_file(out).map_err(io(out))?;
    }
    run("archiving the solver library", Command::new(&ar).arg("rcs").arg(out).arg(&merged))?;
    Ok(())
}

fn c_compiler(req: &ExportRequest) -> PathBuf {
    req.c_compiler.clone().or_else(|| std::env::var_os("CC").map(PathBuf::from)).unwrap_or_else(|| PathBuf::from("cc"))
}

/// Links the library against the kernels and runs a creation in a block of exactly
/// `<model>_memory_size()` bytes. Returns (bytes the creation used, the reported size,
/// the alignment).
fn measure_memory(
    m: &Manifest,
    model_dir: &Path,
    ws: &Workspace,
    req: &ExportRequest,
    library: &Path,
) -> Result<(usize, usize, usize), ExportError> {
    let name = &m.name;
    let src = ws.root.join("measure.c");
    write(
        &src,
        &format!(
            "/* Creation of the `{name}` solver in a block of exactly memory_size() bytes. */\n\
             #include <stdio.h>\n#include <stdlib.h>\n\
             int {name}_create(void *mem, size_t bytes, void **out);\n\
             int {name}_memory_used(const void *solver, size_t *bytes);\n\
             size_t {name}_memory_size(void);\n\
             size_t {name}_memory_align(void);\n\
             int main(void) {{\n\
             \x20   size_t bytes = {name}_memory_size(), used = 0;\n\
             \x20   void *mem = malloc(bytes), *solver = NULL;\n\
             \x20   if (!mem) {{ fprintf(stderr, \"no scratch memory\\n\"); return 1; }}\n\
             \x20   int rc = {name}_create(mem, bytes, &solver);\n\
             \x20   if (rc != 0) {{ fprintf(stderr, \"create failed: %d\\n\", rc); return 1; }}\n\
             \x20   rc = {name}_memory_used(solver, &used);\n\
             \x20   if (rc != 0) {{ fprintf(stderr, \"memory_used failed: %d\\n\", rc); return 1; }}\n\
             \x20   printf(\"required %zu\\nbaked %zu\\nalign %zu\\n\", used, {name}_memory_size(), {name}_memory_align());\n\
             \x20   return 0;\n}}\n"
        ),
    )?;
    // The kernels are never called by a creation, but the link needs their symbols: use the
    // library the build script compiled, else compile the sources quickly.
    let mut kernel_inputs: Vec<PathBuf> = Vec::new();
    let prebuilt = model_dir.join(format!("lib{}.a", crate::compile::library_name(name)));
    if prebuilt.is_file() {
        kernel_inputs.push(prebuilt);
    } else {
        kernel_inputs.extend(m.functions.values().map(|f| model_dir.join(&f.file)));
    }
    let exe = ws.root.join("measure");
    let mut cmd = Command::new(c_compiler(req));
    cmd.arg("-O0").arg("-o").arg(&exe).arg(&src).arg(library).args(&kernel_inputs);
    cmd.args(NATIVE_LIBS.split_whitespace());
    run("linking the memory measurement (C compiler)", &mut cmd)?;
    let out = run("running the memory measurement", &mut Command::new(&exe))?;
    let value = |key: &str| out.lines().find_map(|l| l.strip_prefix(key).and_then(|v| v.trim().parse::<usize>().ok()));
    match (value("required "), value("baked "), value("align ")) {
        (Some(required), Some(baked), Some(align)) if required > 0 => Ok((required, baked, align)),
        _ => Err(ExportError::Measure(format!("unexpected output: {out}"))),
    }
}

fn prepare_out_dir(out: &Path) -> Result<(), ExportError> {
    if out.exists() {
        let mut entries = std::fs::read_dir(out).map_err(io(out))?;
        let empty = entries.next().is_none();
        if !empty && !out.join(MARKER_FILE).is_file() {
            return Err(ExportError::OutDirInUse { path: out.to_path_buf() });
        }
        for sub in ["kernels", "lib", "build"] {
            let p = out.join(sub);
            if p.is_dir() {
                std::fs::remove_dir_all(&p).map_err(io(&p))?;
            }
        }
    }
    std::fs::create_dir_all(out).map_err(io(out))
}

fn human_size(bytes: u64) -> String {
    if bytes >= 1 << 20 {
        format!("{:.1} MiB", bytes as f64 / (1u64 << 20) as f64)
    } else {
        format!("{:.1} KiB", bytes as f64 / 1024.0)
    }
}

/// Exports one generated model as a C library folder (see the module docs).
pub fn export_model(req: &ExportRequest) -> Result<ExportSummary, ExportError> {
    let (model_dir, m) = resolve_model(&req.generated_dir, &req.model)?;
    let names = header_names(&m)?;
    let name = m.name.clone();
    let upper = name.to_ascii_uppercase();

    // 1. the static library, built once; its memory requirement read from it
    let build_dir = match &req.build_dir {
        Some(d) => d.clone(),
        None => req.runtime_dir.join("..").join("target").join("export"),
    };
    std::fs::create_dir_all(&build_dir).map_err(io(&build_dir))?;
    let build_dir = build_dir.canonicalize().map_err(io(&build_dir))?;
    let ws = Workspace {
        root: build_dir.join(&name),
        target: build_dir.join("target"),
        pkg: format!("{name}_solver"),
    };
    std::fs::create_dir_all(&ws.root).map_err(io(&ws.root))?;
    // Exports of one model share this workspace (the measurement rewrites it): one at a time,
    // across threads and processes. Released when `_lock` is dropped at the end.
    let lock_path = ws.root.join(".export.lock");
    let _lock = std::fs::File::create(&lock_path).map_err(io(&lock_path))?;
    _lock.lock().map_err(io(&lock_path))?;
    write_workspace(&m, &ws, &req.runtime_dir)?;
    let t = Instant::now();
    let built = build_staticlib(&ws, &req.cargo)?;
    let cargo_seconds = t.elapsed().as_secs_f64();
    let library = ws.root.join(format!("lib{name}_solver.a"));
    finish_library(&m, &ws, &built, &library)?;
    let native_libs = NATIVE_LIBS.to_string();
    // A creation in a block of the reported size must work and use no more.
    let (used, memory_size, memory_align) = measure_memory(&m, &model_dir, &ws, req, &library)?;
    if used > memory_size {
        return Err(ExportError::Measure(format!("a creation used {used} bytes, the library reports {memory_size}")));
    }

    // 2. the folder
    let out = &req.out_dir;
    prepare_out_dir(out)?;
    let mut files = Vec::new();
    let put = |files: &mut Vec<PathBuf>, rel: &str, text: &str| -> Result<(), ExportError> {
        write(&out.join(rel), text)?;
        files.push(PathBuf::from(rel));
        Ok(())
    };
    put(&mut files, MARKER_FILE, &format!("exported model {name}\n"))?;
    let mut kernel_sources = Vec::new();
    for f in m.functions.values() {
        let src = model_dir.join(&f.file);
        let text = std::fs::read_to_string(&src).map_err(io(&src))?;
        put(&mut files, &format!("kernels/{}", f.file), &text)?;
        kernel_sources.push(format!("kernels/{}", f.file));
    }
    let manifest_src = model_dir.join("manifest.json");
    put(&mut files, "manifest.json", &std::fs::read_to_string(&manifest_src).map_err(io(&manifest_src))?)?;

    let lib_rel = format!("lib/lib{name}_solver.a");
    let lib_dst = out.join(&lib_rel);
    std::fs::create_dir_all(out.join("lib")).map_err(io(&out.join("lib")))?;
    std::fs::copy(&library, &lib_dst).map_err(io(&library))?;
    files.push(PathBuf::from(&lib_rel));
    let library_bytes = std::fs::metadata(&lib_dst).map_err(io(&lib_dst))?.len();

    let d = m.dims;
    let integrator = format!("{} x{}", m.integrator.method, m.integrator.substeps);
    let model_file_name =
        m.model_file.file_name().map_or_else(|| m.model_file.display().to_string(), |f| f.to_string_lossy().into_owned());
    let first_param = m.parameters.iter().min_by_key(|p| p.offset).map_or_else(|| "NAME".to_string(), |p| c_upper(&p.name));
    let vars: Vec<(&str, String)> = vec![
        ("model", name.clone()),
        ("MODEL", upper.clone()),
        ("display", m.display_name.clone()),
        ("model_file", format!("models/{model_file_name}")),
        ("model_file_name", format!("models/{model_file_name}")),
        ("input_hash", m.input_hash.clone()),
        ("input_hash_short", m.input_hash.chars().take(12).collect()),
        ("casadi", m.casadi_version.clone()),
        ("integrator", integrator),
        ("tau", c_double(m.tau)),
        ("tau_c", c_double(m.tau)),
        ("nx", d.nx.to_string()),
        ("nu", d.nu.to_string()),
        ("np", d.np.to_string()),
        ("nh", d.nh.to_string()),
        ("nh_e", d.nh_e.to_string()),
        ("n", m.horizon.to_string()),
        ("memory_size", memory_size.to_string()),
        ("memory_align", memory_align.to_string()),
        ("dim_defines", dim_defines(&upper, &m)),
        ("state_defines", names.states.clone()),
        ("input_defines", names.inputs.clone()),
        ("param_defines", names.params.clone()),
        ("constraint_rows", names.rows.clone()),
        ("native_libs", native_libs.clone()),
        ("kernel_sources", kernel_sources.join(" \\\n              ")),
        ("target", host_triple().unwrap_or_else(|| "the host".into())),
        ("lib_size", format!("{} ({library_bytes} bytes)", human_size(library_bytes))),
        ("first_param", first_param),
        (
            "example_what",
            req.example.as_ref().map_or_else(
                || "solves with default parameters and x0 = 0 and prints status, iterations, objective, u_0".into(),
                |e| e.description.clone(),
            ),
        ),
    ];
    let header_rel = format!("{name}.h");
    put(&mut files, &header_rel, &fill(HEADER_TEMPLATE, &vars))?;
    put(&mut files, "Makefile", &fill(MAKEFILE_TEMPLATE, &vars))?;
    put(&mut files, "README.md", &fill(README_TEMPLATE, &vars))?;
    let example = req.example.as_ref().map_or(EXAMPLE_GENERIC_TEMPLATE, |e| e.template.as_str());
    put(&mut files, "example.c", &fill(example, &vars))?;

    Ok(ExportSummary {
        model: name.clone(),
        display_name: m.display_name.clone(),
        out_dir: out.clone(),
        header: out.join(header_rel),
        solver_library: lib_dst,
        library_bytes,
        memory_size,
        memory_align,
        native_libs,
        files,
        cargo_seconds,
    })
}

fn host_triple() -> Option<String> {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let out = Command::new(rustc).arg("-vV").output().ok()?;
    String::from_utf8_lossy(&out.stdout).lines().find_map(|l| l.strip_prefix("host: ").map(|h| h.trim().to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn c_identifiers_and_literals() {
        assert_eq!(c_upper("ellipse[obs=0,disc=1]"), "ELLIPSE_OBS_0_DISC_1");
        assert_eq!(c_upper("theta_start"), "THETA_START");
        assert_eq!(c_double(1.0), "1.0");
        assert_eq!(c_double(0.1), "0.1");
        assert_eq!(c_double(1e-300), "1e-300");
        assert_eq!(c_double(f64::NEG_INFINITY), "-INFINITY");
    }

    #[test]
    fn templates_have_no_unfilled_placeholders_after_fill() {
        let vars: Vec<(&str, String)> = ["model", "MODEL", "display"].iter().map(|k| (*k, "m".to_string())).collect();
        let s = fill("{{model}}_{{MODEL}} {{display}}", &vars);
        assert_eq!(s, "m_m m");
        // every placeholder of the shipped templates is one the exporter fills
        let known = [
            "model",
            "MODEL",
            "display",
            "model_file",
            "model_file_name",
            "input_hash",
            "input_hash_short",
            "casadi",
            "integrator",
            "tau",
            "tau_c",
            "nx",
            "nu",
            "np",
            "nh",
            "nh_e",
            "n",
            "memory_size",
            "memory_align",
            "state_defines",
            "input_defines",
            "param_defines",
            "dim_defines",
            "constraint_rows",
            "native_libs",
            "kernel_sources",
            "target",
            "lib_size",
            "first_param",
            "example_what",
        ];
        for t in [HEADER_TEMPLATE, MAKEFILE_TEMPLATE, README_TEMPLATE, EXAMPLE_GENERIC_TEMPLATE] {
            let mut rest = t;
            while let Some(i) = rest.find("{{") {
                let after = &rest[i + 2..];
                let j = after.find("}}").expect("unterminated placeholder");
                assert!(known.contains(&&after[..j]), "unknown placeholder {{{{{}}}}}", &after[..j]);
                rest = &after[j + 2..];
            }
        }
    }
}
