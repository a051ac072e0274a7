//! Where an evaluation writes: a results folder that appears complete or not at all, and the
//! run and timing files.
//!
//! [`ResultsDir::prepare`] refuses an existing non-empty folder unless `force` is set (and,
//! even then, one that does not look like a results folder), and creates a staging folder
//! `.<name>.incomplete-<pid>` beside it, marked by an [`INCOMPLETE_MARKER`] file. Everything is
//! written there; [`ResultsDir::commit`] removes the marker and renames the staging folder to
//! the target (the old target, with `force`, is moved aside first and removed after). An
//! evaluation that is interrupted before the commit therefore leaves the old results complete
//! and untouched, and its partial results in a folder whose name and marker say `incomplete`;
//! stale files of an earlier evaluation never mix with new ones.
//!
//! Run files (`runs/<run>.json`, a [`RunRecord`]) are deterministic: they contain no wall
//! time. The measured times of a run are in its timing file (`timing/<run>.json`, a
//! [`RunTiming`]); [`load_run`] reads both back into one record.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{io_err, EvalError};
use crate::simulator::RunRecord;

/// File that marks a staging folder whose evaluation has not completed.
pub const INCOMPLETE_MARKER: &str = "INCOMPLETE";

/// Files whose presence makes a folder a results folder that `force` may replace.
const RESULT_FILES: [&str; 4] = ["metrics.json", "report.md", INCOMPLETE_MARKER, super::shard::SHARD_FILE];

/// A results folder being written (see the module docs).
#[derive(Debug)]
pub struct ResultsDir {
    target: PathBuf,
    staging: PathBuf,
    force: bool,
}

fn non_empty(dir: &Path) -> Result<bool, EvalError> {
    Ok(std::fs::read_dir(dir).map_err(io_err(dir))?.next().is_some())
}

fn check_target(target: &Path, force: bool) -> Result<(), EvalError> {
    if !target.exists() {
        return Ok(());
    }
    if !target.is_dir() {
        return Err(EvalError::OutputExists { path: target.display().to_string(), why: "it exists and is not a folder".into() });
    }
    if !non_empty(target)? {
        return Ok(());
    }
    if !force {
        return Err(EvalError::OutputExists {
            path: target.display().to_string(),
            why: "it is not empty; choose another folder or pass --force to replace its contents".into(),
        });
    }
    if !RESULT_FILES.iter().any(|f| target.join(f).exists()) {
        return Err(EvalError::OutputExists {
            path: target.display().to_string(),
            why: "it does not look like a results folder (no metrics.json, report.md, shard.json or INCOMPLETE), so --force will not remove it".into(),
        });
    }
    Ok(())
}

impl ResultsDir {
    /// Check `target` and create the staging folder.
    pub fn prepare(target: &Path, force: bool) -> Result<Self, EvalError> {
        check_target(target, force)?;
        let name = target
            .file_name()
            .ok_or_else(|| EvalError::OutputExists { path: target.display().to_string(), why: "it has no folder name".into() })?
            .to_string_lossy()
            .to_string();
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(io_err(&parent))?;
        let staging = parent.join(format!(".{name}.incomplete-{}", std::process::id()));
        if staging.exists() {
            std::fs::remove_dir_all(&staging).map_err(io_err(&staging))?;
        }
        std::fs::create_dir_all(&staging).map_err(io_err(&staging))?;
        let marker = staging.join(INCOMPLETE_MARKER);
        std::fs::write(&marker, format!("This evaluation into {} did not complete (process {}).\n", target.display(), std::process::id()))
            .map_err(io_err(&marker))?;
        Ok(Self { target: target.to_path_buf(), staging, force })
    }

    /// The folder to write into (the staging folder).
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// The folder the results will have after [`ResultsDir::commit`].
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Publish the results under the target name (see the module docs).
    pub fn commit(self) -> Result<PathBuf, EvalError> {
        check_target(&self.target, self.force)?;
        let marker = self.staging.join(INCOMPLETE_MARKER);
        std::fs::remove_file(&marker).map_err(io_err(&marker))?;
        let old = self.staging.with_file_name(format!(
            ".{}.old-{}",
            self.target.file_name().map_or_else(String::new, |n| n.to_string_lossy().to_string()),
            std::process::id()
        ));
        let replaced = self.target.exists();
        if replaced {
            if old.exists() {
                std::fs::remove_dir_all(&old).map_err(io_err(&old))?;
            }
            std::fs::rename(&self.target, &old).map_err(io_err(&self.target))?;
        }
        std::fs::rename(&self.staging, &self.target).map_err(io_err(&self.target))?;
        if replaced {
            std::fs::remove_dir_all(&old).map_err(io_err(&old))?;
        }
        Ok(self.target)
    }
}

/// The measured (wall-clock) times of one run: everything of a run that is not deterministic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct RunTiming {
    /// Solve time of every controller call [ms], in the order of [`RunRecord::controls`].
    pub solve_ms: Vec<f64>,
    /// Wall time of the run (simulation + metrics) [s].
    pub wall_s: f64,
}

impl RunTiming {
    /// The times of a record.
    pub fn of(record: &RunRecord, wall_s: f64) -> Self {
        Self { solve_ms: record.controls.iter().map(|c| c.solve_ms).collect(), wall_s }
    }

    /// Put the solve times back into a record read from its run file.
    pub fn apply(&self, record: &mut RunRecord) -> Result<(), String> {
        if self.solve_ms.len() != record.controls.len() {
            return Err(format!("timing file has {} solve times for {} controller calls", self.solve_ms.len(), record.controls.len()));
        }
        for (c, t) in record.controls.iter_mut().zip(&self.solve_ms) {
            c.solve_ms = *t;
        }
        Ok(())
    }
}

/// Write `value` as JSON.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), EvalError> {
    let text = serde_json::to_string(value).map_err(io_err(path))?;
    std::fs::write(path, text).map_err(io_err(path))
}

/// The timing file of a run file: `runs/x.json` -> `timing/x.json`; a run file elsewhere
/// (`run --run-file f.json`) has `f.timing.json` beside it.
pub fn timing_path(run_file: &Path) -> PathBuf {
    let parent = run_file.parent().unwrap_or(Path::new(""));
    match (parent.file_name(), run_file.file_name()) {
        (Some(d), Some(f)) if d == "runs" => parent.with_file_name("timing").join(f),
        _ => run_file.with_extension("timing.json"),
    }
}

/// Write a run file and its timing file.
pub fn write_run(run_file: &Path, record: &RunRecord, wall_s: f64) -> Result<PathBuf, EvalError> {
    write_json(run_file, record)?;
    let timing = timing_path(run_file);
    if let Some(d) = timing.parent() {
        std::fs::create_dir_all(d).map_err(io_err(d))?;
    }
    write_json(&timing, &RunTiming::of(record, wall_s))?;
    Ok(timing)
}

/// Read a run file and, when it exists, its timing file (solve times back into the record).
pub fn load_run(run_file: &Path) -> Result<RunRecord, EvalError> {
    let text = std::fs::read_to_string(run_file).map_err(io_err(run_file))?;
    let mut record: RunRecord = serde_json::from_str(&text).map_err(io_err(run_file))?;
    let timing = timing_path(run_file);
    if timing.exists() {
        let text = std::fs::read_to_string(&timing).map_err(io_err(&timing))?;
        let t: RunTiming = serde_json::from_str(&text).map_err(io_err(&timing))?;
        t.apply(&mut record).map_err(|m| EvalError::Io { path: timing.display().to_string(), message: m })?;
    }
    Ok(record)
}
