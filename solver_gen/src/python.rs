//! Finding a Python interpreter with the pinned CasADi, bootstrapping a private venv if needed.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::Error;

/// The CasADi version every model is generated with.
pub const CASADI_VERSION: &str = "3.7.2";

/// Environment variable naming the Python interpreter to use instead of `python3`.
pub const PYTHON_ENV: &str = "MPC_CODEGEN_PYTHON";

/// Name of the private venv directory inside the cargo target directory
/// (`<target>/codegen-venv`), where the build creates it when no interpreter has the pinned
/// CasADi.
pub const VENV_DIR_NAME: &str = "codegen-venv";

/// An interpreter that imports the pinned CasADi.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Python {
    /// Path or command name of the interpreter.
    pub program: PathBuf,
}

/// What [`find_python`] did, for `cargo:warning=` lines.
pub type Log<'a> = &'a mut dyn FnMut(&str);

/// Result of probing one interpreter.
enum Probe {
    /// The interpreter could not be started.
    Missing(String),
    /// It runs; CasADi is absent (`None`) or has this version.
    Runs(Option<String>),
}

fn probe(program: &Path) -> Probe {
    let out = Command::new(program)
        .args(["-c", "import casadi, sys; sys.stdout.write(casadi.__version__)"])
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output();
    match out {
        Err(e) => Probe::Missing(e.to_string()),
        Ok(o) if o.status.success() => Probe::Runs(Some(String::from_utf8_lossy(&o.stdout).trim().to_string())),
        Ok(_) => {
            // Distinguish "no casadi" from "not a Python at all".
            match Command::new(program).args(["-c", "pass"]).output() {
                Ok(o) if o.status.success() => Probe::Runs(None),
                Ok(o) => Probe::Missing(String::from_utf8_lossy(&o.stderr).trim().to_string()),
                Err(e) => Probe::Missing(e.to_string()),
            }
        }
    }
}

/// Python executable inside a venv directory.
pub fn venv_python(venv: &Path) -> PathBuf {
    if cfg!(windows) {
        venv.join("Scripts").join("python.exe")
    } else {
        venv.join("bin").join("python")
    }
}

/// Finds an interpreter importing CasADi [`CASADI_VERSION`].
///
/// Order: `$MPC_CODEGEN_PYTHON` (if set) or `python3`; if that lacks the pinned CasADi, the
/// venv at `venv_dir` (reused when it already has it, otherwise created from the base
/// interpreter and `pip install casadi==3.7.2` run in it). Progress goes to `log`.
pub fn find_python(venv_dir: &Path, log: Log<'_>) -> Result<Python, Error> {
    let explicit = std::env::var_os(PYTHON_ENV).filter(|p| !p.is_empty()).map(PathBuf::from);
    find_python_from(explicit.as_deref(), venv_dir, log)
}

/// [`find_python`] with the interpreter named by `explicit` (as `$MPC_CODEGEN_PYTHON`) instead
/// of reading the environment. An existing venv that imports the pinned CasADi is reused, never
/// re-created.
pub fn find_python_from(explicit: Option<&Path>, venv_dir: &Path, log: Log<'_>) -> Result<Python, Error> {
    let (base, from_env) = match explicit {
        Some(p) => (p.to_path_buf(), true),
        None => (PathBuf::from("python3"), false),
    };
    match probe(&base) {
        Probe::Missing(reason) => {
            let hint = if from_env {
                format!("{PYTHON_ENV}={} does not run", base.display())
            } else {
                "no `python3` on PATH".to_string()
            };
            Err(Error::PythonMissing {
                message: format!(
                    "{hint} ({reason}). Install Python 3 (>= 3.9, with the venv module), or set \
                     {PYTHON_ENV} to an interpreter, ideally one with `pip install casadi=={CASADI_VERSION}`"
                ),
            })
        }
        Probe::Runs(Some(v)) if v == CASADI_VERSION => Ok(Python { program: base }),
        Probe::Runs(found) => {
            let what = found.map_or("has no casadi".to_string(), |v| format!("has casadi {v}"));
            let venv_py = venv_python(venv_dir);
            if let Probe::Runs(Some(v)) = probe(&venv_py) {
                if v == CASADI_VERSION {
                    return Ok(Python { program: venv_py });
                }
            }
            log(&format!(
                "{} {what}; creating a private venv with casadi=={CASADI_VERSION} in {}",
                base.display(),
                venv_dir.display()
            ));
            create_venv(&base, venv_dir, log)?;
            Ok(Python { program: venv_python(venv_dir) })
        }
    }
}

fn run(cmd: &mut Command, what: &str) -> Result<(), Error> {
    let out = cmd.output().map_err(|e| Error::Bootstrap { message: format!("{what}: {e}") })?;
    if out.status.success() {
        Ok(())
    } else {
        Err(Error::Bootstrap {
            message: format!(
                "{what} failed ({}):\n{}{}",
                out.status,
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            ),
        })
    }
}

/// Builds the venv next to its final place and renames it in, so that a concurrent or
/// interrupted build never sees a half-installed venv.
fn create_venv(base: &Path, venv_dir: &Path, log: Log<'_>) -> Result<(), Error> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| Error::Io { path, source }
    };
    let parent = venv_dir.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(io(parent))?;
    let file_name = venv_dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "venv".into());
    let staging = parent.join(format!(".{file_name}.tmp-{}", std::process::id()));
    if staging.exists() {
        std::fs::remove_dir_all(&staging).map_err(io(&staging))?;
    }
    run(Command::new(base).arg("-m").arg("venv").arg(&staging), "python -m venv")?;
    log(&format!("pip install casadi=={CASADI_VERSION} (one-off, reused by later builds)"));
    run(
        Command::new(venv_python(&staging))
            .args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check"])
            .arg(format!("casadi=={CASADI_VERSION}")),
        "pip install casadi",
    )?;
    if venv_dir.exists() {
        // A stale or broken venv (or one a concurrent build just finished).
        if let Probe::Runs(Some(v)) = probe(&venv_python(venv_dir)) {
            if v == CASADI_VERSION {
                let _ = std::fs::remove_dir_all(&staging);
                return Ok(());
            }
        }
        std::fs::remove_dir_all(venv_dir).map_err(io(venv_dir))?;
    }
    std::fs::rename(&staging, venv_dir).map_err(io(venv_dir))?;
    match probe(&venv_python(venv_dir)) {
        Probe::Runs(Some(v)) if v == CASADI_VERSION => Ok(()),
        _ => Err(Error::Bootstrap { message: format!("the venv at {} does not import casadi {CASADI_VERSION}", venv_dir.display()) }),
    }
}

/// The cargo target directory containing `out_dir` (the nearest ancestor holding
/// `CACHEDIR.TAG`, which cargo writes there), else `out_dir` itself.
pub fn target_dir_of(out_dir: &Path) -> PathBuf {
    out_dir
        .ancestors()
        .find(|d| d.join("CACHEDIR.TAG").is_file())
        .map(Path::to_path_buf)
        .unwrap_or_else(|| out_dir.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Serialises the tests that write an executable and then run it: a child forked by one
    /// test while another still holds its script open for writing inherits that descriptor until
    /// its exec, and running the script then fails with ETXTBSY ("Text file busy").
    static EXEC_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

    #[cfg(unix)]
    fn fake_python(path: &Path, casadi: Option<&str>) {
        use std::os::unix::fs::PermissionsExt;
        // `-c pass` succeeds; the casadi probe prints the version or fails like a missing module.
        let probe = match casadi {
            Some(v) => format!("printf '%s' '{v}'; exit 0"),
            None => "echo 'ModuleNotFoundError: casadi' >&2; exit 1".to_string(),
        };
        let script = format!("#!/bin/sh\ncase \"$2\" in pass) exit 0;; esac\n{probe}\n");
        std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
        std::fs::write(path, script).expect("write");
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    }

    #[cfg(unix)]
    #[test]
    fn an_existing_venv_with_the_pinned_casadi_is_reused_not_recreated() {
        let _serial = EXEC_LOCK.lock().unwrap_or_else(|e| e.into_inner());
        let tmp = tempfile::tempdir().expect("tempdir");
        let base = tmp.path().join("base/python3");
        fake_python(&base, None);
        let venv = tmp.path().join(VENV_DIR_NAME);
        fake_python(&venv_python(&venv), Some(CASADI_VERSION));
        let marker = venv.join("marker");
        std::fs::write(&marker, "kept").expect("marker");
        let mut log = Vec::new();
        let found = find_python_from(Some(&base), &venv, &mut |l| log.push(l.to_string())).expect("found");
        assert_eq!(found.program, venv_python(&venv));
        assert!(log.is_empty(), "bootstrap ran: {log:?}");
        assert!(marker.is_file(), "the venv was re-created");
    }

    #[cfg(unix)]
    #[test]
    fn an_interpreter_with_the_pinned_casadi_is_used_directly() {
        let _serial = EXEC_LOCK.lock().unwrap_or_else(|e| e.into_inner());
        let tmp = tempfile::tempdir().expect("tempdir");
        let base = tmp.path().join("python3");
        fake_python(&base, Some(CASADI_VERSION));
        let found = find_python_from(Some(&base), &tmp.path().join("no-venv"), &mut |_| {}).expect("found");
        assert_eq!(found.program, base);
        assert!(!tmp.path().join("no-venv").exists());
    }
}
