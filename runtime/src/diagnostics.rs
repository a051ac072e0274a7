//! Snapshots of a failing solve, as JSON, to re-solve offline.
//!
//! * [`QpSnapshot`]: one [`OcpQp`] with the QP settings, e.g. the QP of the iteration where
//!   the QP solver failed (`SqpSolver::qp`).
//! * [`NlpSnapshot`]: everything needed to repeat an SQP solve: model name, x̂_0, parameters,
//!   bounds, soft penalties, the initial guess and the settings; [`resolve`] re-runs it.
//!
//! JSON has no infinities: non-finite numbers are written as the strings `"inf"`, `"-inf"`
//! and `"nan"` and read back as such.

use alloc::string::String;
use alloc::vec::Vec;
use core::fmt;

use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::kernel::{OcpDims, OcpKernels, SoftPenalty};
use crate::qp::{OcpQp, QpError, QpReport, QpSettings, QpSolution, QpSolver, QpStage};
use crate::sqp::{OcpProblem, QpSettingsDef, SqpError, SqpSettings, SqpSolver};

/// A snapshot failed to (de)serialise or does not fit the model.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    /// Malformed JSON or wrong fields.
    #[error("snapshot JSON: {0}")]
    Json(String),
    /// The snapshot was taken with another model.
    #[error("snapshot is for model `{snapshot}`, the kernels are `{kernels}`")]
    WrongModel {
        /// Model name in the snapshot.
        snapshot: String,
        /// Model name of the kernels.
        kernels: &'static str,
    },
    /// The snapshot's data are inconsistent.
    #[error("snapshot data: {0}")]
    Sqp(#[from] SqpError),
}

/// An f64 that survives JSON: non-finite values as strings.
#[derive(Clone, Copy)]
struct JsonF64(f64);

impl Serialize for JsonF64 {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let v = self.0;
        if v.is_finite() {
            s.serialize_f64(v)
        } else if v.is_nan() {
            s.serialize_str("nan")
        } else if v > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }
}

impl<'de> Deserialize<'de> for JsonF64 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = JsonF64;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a number or one of \"inf\", \"-inf\", \"nan\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<JsonF64, E> {
                Ok(JsonF64(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<JsonF64, E> {
                Ok(JsonF64(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<JsonF64, E> {
                Ok(JsonF64(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<JsonF64, E> {
                match v {
                    "inf" => Ok(JsonF64(f64::INFINITY)),
                    "-inf" => Ok(JsonF64(f64::NEG_INFINITY)),
                    "nan" => Ok(JsonF64(f64::NAN)),
                    _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(V)
    }
}

mod floats {
    use super::JsonF64;
    use alloc::vec::Vec;
    use serde::ser::SerializeSeq;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(v.len()))?;
        for x in v {
            seq.serialize_element(&JsonF64(*x))?;
        }
        seq.end()
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let v: Vec<JsonF64> = Vec::deserialize(d)?;
        Ok(v.into_iter().map(|j| j.0).collect())
    }
}

#[derive(Serialize, Deserialize)]
#[serde(remote = "SoftPenalty")]
struct SoftPenaltyDef {
    l1: f64,
    l2: f64,
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
struct SoftRow(#[serde(with = "SoftPenaltyDef")] SoftPenalty);

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
struct DimsSnapshot {
    nx: usize,
    nu: usize,
    np: usize,
    nh: usize,
    nh_e: usize,
    n: usize,
}

impl From<OcpDims> for DimsSnapshot {
    fn from(d: OcpDims) -> Self {
        DimsSnapshot { nx: d.nx, nu: d.nu, np: d.np, nh: d.nh, nh_e: d.nh_e, n: d.n }
    }
}
impl From<DimsSnapshot> for OcpDims {
    fn from(d: DimsSnapshot) -> Self {
        OcpDims { nx: d.nx, nu: d.nu, np: d.np, nh: d.nh, nh_e: d.nh_e, n: d.n }
    }
}

/// One stage of a [`QpSnapshot`] (same fields as [`QpStage`]).
#[derive(Serialize, Deserialize, Clone, Debug)]
#[allow(missing_docs)]
pub struct QpStageSnapshot {
    pub nu: usize,
    pub ng: usize,
    #[serde(with = "floats")]
    pub h: Vec<f64>,
    #[serde(with = "floats")]
    pub g: Vec<f64>,
    #[serde(with = "floats")]
    pub a: Vec<f64>,
    #[serde(with = "floats")]
    pub b: Vec<f64>,
    #[serde(with = "floats")]
    pub bvec: Vec<f64>,
    #[serde(with = "floats")]
    pub c: Vec<f64>,
    #[serde(with = "floats")]
    pub d: Vec<f64>,
    #[serde(with = "floats")]
    pub lg: Vec<f64>,
    #[serde(with = "floats")]
    pub ug: Vec<f64>,
    #[serde(with = "floats")]
    pub lbx: Vec<f64>,
    #[serde(with = "floats")]
    pub ubx: Vec<f64>,
    #[serde(with = "floats")]
    pub lbu: Vec<f64>,
    #[serde(with = "floats")]
    pub ubu: Vec<f64>,
    soft: Vec<Option<SoftRow>>,
}

/// A QP and its solver settings, serialisable to JSON.
#[derive(Serialize, Deserialize, Clone, Debug)]
pub struct QpSnapshot {
    /// Number of states.
    pub nx: usize,
    /// Fixed x_0 (step).
    #[serde(with = "floats")]
    pub x0: Vec<f64>,
    /// Stages 0..=N.
    pub stages: Vec<QpStageSnapshot>,
    /// QP settings in use.
    #[serde(with = "QpSettingsDef")]
    pub settings: QpSettings,
}

impl QpSnapshot {
    /// Copies `qp` and `settings`.
    pub fn new(qp: &OcpQp, settings: &QpSettings) -> Self {
        let stages = qp
            .stages
            .iter()
            .map(|s| QpStageSnapshot {
                nu: s.nu,
                ng: s.ng,
                h: s.h.clone(),
                g: s.g.clone(),
                a: s.a.clone(),
                b: s.b.clone(),
                bvec: s.bvec.clone(),
                c: s.c.clone(),
                d: s.d.clone(),
                lg: s.lg.clone(),
                ug: s.ug.clone(),
                lbx: s.lbx.clone(),
                ubx: s.ubx.clone(),
                lbu: s.lbu.clone(),
                ubu: s.ubu.clone(),
                soft: s.soft.iter().map(|p| p.map(SoftRow)).collect(),
            })
            .collect();
        QpSnapshot { nx: qp.nx, x0: qp.x0.clone(), stages, settings: *settings }
    }
    /// The snapshot of the last QP of `solver` (e.g. after a `QpFailure`), with the settings
    /// of its last attempt (the fallback regularisation if the first attempt failed).
    pub fn of_solver<K: OcpKernels>(solver: &crate::sqp::SqpSolverIn<'_, K>) -> Self {
        Self::new(&solver.qp(), &solver.last_qp_settings())
    }
    /// Rebuilds the QP.
    pub fn to_qp(&self) -> OcpQp {
        let stages = self
            .stages
            .iter()
            .map(|s| QpStage {
                nu: s.nu,
                ng: s.ng,
                h: s.h.clone(),
                g: s.g.clone(),
                a: s.a.clone(),
                b: s.b.clone(),
                bvec: s.bvec.clone(),
                c: s.c.clone(),
                d: s.d.clone(),
                lg: s.lg.clone(),
                ug: s.ug.clone(),
                lbx: s.lbx.clone(),
                ubx: s.ubx.clone(),
                lbu: s.lbu.clone(),
                ubu: s.ubu.clone(),
                soft: s.soft.iter().map(|p| p.map(|r| r.0)).collect(),
            })
            .collect();
        OcpQp { nx: self.nx, stages, x0: self.x0.clone() }
    }
    /// JSON text.
    pub fn to_json(&self) -> Result<String, SnapshotError> {
        serde_json::to_string(self).map_err(|e| SnapshotError::Json(alloc::format!("{e}")))
    }
    /// Parses JSON text written by [`to_json`](Self::to_json).
    pub fn from_json(json: &str) -> Result<Self, SnapshotError> {
        serde_json::from_str(json).map_err(|e| SnapshotError::Json(alloc::format!("{e}")))
    }
    /// Re-solves the QP with the stored settings (allocates a fresh solver).
    pub fn solve(&self) -> Result<(QpSolution, QpReport), QpError> {
        let qp = self.to_qp();
        let mut solver = QpSolver::new(&qp, self.settings)?;
        let mut sol = QpSolution::for_qp(&qp);
        let rep = solver.solve(&qp, &mut sol)?;
        Ok((sol, rep))
    }
}

/// The data of one SQP solve: enough to repeat it offline with the same kernels.
#[derive(Serialize, Deserialize, Clone, Debug)]
pub struct NlpSnapshot {
    /// Model name (`ModelInfo::name`).
    pub model: String,
    dims: DimsSnapshot,
    /// Measured initial state.
    #[serde(with = "floats")]
    pub x0: Vec<f64>,
    /// Parameters, (N+1) x np.
    #[serde(with = "floats")]
    pub params: Vec<f64>,
    #[serde(with = "floats")]
    lbx: Vec<f64>,
    #[serde(with = "floats")]
    ubx: Vec<f64>,
    #[serde(with = "floats")]
    lbu: Vec<f64>,
    #[serde(with = "floats")]
    ubu: Vec<f64>,
    #[serde(with = "floats")]
    lh: Vec<f64>,
    #[serde(with = "floats")]
    uh: Vec<f64>,
    soft: Vec<Option<SoftRow>>,
    /// Initial guess of the states, (N+1) x nx.
    #[serde(with = "floats")]
    pub guess_x: Vec<f64>,
    /// Initial guess of the inputs, N x nu.
    #[serde(with = "floats")]
    pub guess_u: Vec<f64>,
    /// SQP settings.
    pub settings: SqpSettings,
}

impl NlpSnapshot {
    /// Snapshot of `problem` with the settings of `solver` and the guess its last solve
    /// started from (call right after the failing solve).
    pub fn new<K: OcpKernels>(solver: &crate::sqp::SqpSolverIn<'_, K>, problem: &crate::sqp::OcpProblemIn<'_>) -> Self {
        let (gx, gu) = solver.last_initial_guess();
        NlpSnapshot {
            model: String::from(problem.model),
            dims: problem.dims.into(),
            x0: problem.x0.to_vec(),
            params: problem.params.to_vec(),
            lbx: problem.lbx.to_vec(),
            ubx: problem.ubx.to_vec(),
            lbu: problem.lbu.to_vec(),
            ubu: problem.ubu.to_vec(),
            lh: problem.lh.to_vec(),
            uh: problem.uh.to_vec(),
            soft: problem.soft.iter().map(|p| p.map(SoftRow)).collect(),
            guess_x: gx.to_vec(),
            guess_u: gu.to_vec(),
            settings: *solver.settings(),
        }
    }
    /// JSON text.
    pub fn to_json(&self) -> Result<String, SnapshotError> {
        serde_json::to_string(self).map_err(|e| SnapshotError::Json(alloc::format!("{e}")))
    }
    /// Parses JSON text written by [`to_json`](Self::to_json).
    pub fn from_json(json: &str) -> Result<Self, SnapshotError> {
        serde_json::from_str(json).map_err(|e| SnapshotError::Json(alloc::format!("{e}")))
    }
    /// Rebuilds the problem for `kernels`' model (checks the name and every field).
    pub fn to_problem<K: OcpKernels>(&self, kernels: &K) -> Result<OcpProblem, SnapshotError> {
        let info = kernels.info();
        if self.model != info.name {
            return Err(SnapshotError::WrongModel { snapshot: self.model.clone(), kernels: info.name });
        }
        if OcpDims::from(self.dims) != info.dims {
            return Err(SqpError::ModelMismatch.into());
        }
        let p = OcpProblem::new(info)?;
        let d = info.dims;
        let len = |what: &'static str, got: usize, expected: usize| {
            if got == expected {
                Ok(())
            } else {
                Err(SqpError::Dimension { what, expected, got })
            }
        };
        len("x0", self.x0.len(), d.nx)?;
        len("parameters", self.params.len(), (d.n + 1) * d.np)?;
        len("state bounds", self.lbx.len(), (d.n + 1) * d.nx)?;
        len("state bounds", self.ubx.len(), (d.n + 1) * d.nx)?;
        len("input bounds", self.lbu.len(), d.n * d.nu)?;
        len("input bounds", self.ubu.len(), d.n * d.nu)?;
        len("constraint bounds", self.lh.len(), d.n * d.nh + d.nh_e)?;
        len("constraint bounds", self.uh.len(), d.n * d.nh + d.nh_e)?;
        len("soft penalties", self.soft.len(), d.nh + d.nh_e)?;
        p.x0.copy_from_slice(&self.x0);
        p.params.copy_from_slice(&self.params);
        p.lbx.copy_from_slice(&self.lbx);
        p.ubx.copy_from_slice(&self.ubx);
        p.lbu.copy_from_slice(&self.lbu);
        p.ubu.copy_from_slice(&self.ubu);
        p.lh.copy_from_slice(&self.lh);
        p.uh.copy_from_slice(&self.uh);
        for (d, s) in p.soft.iter_mut().zip(&self.soft) {
            *d = s.map(|r| r.0);
        }
        p.validate()?;
        Ok(p)
    }
}

/// Re-solves a snapshot offline: builds a solver with the snapshot's settings on `kernels`,
/// sets its initial guess and solves. Returns the solver (report, iterate) and the problem.
pub fn resolve<K: OcpKernels>(kernels: K, snapshot: &NlpSnapshot) -> Result<(SqpSolver<K>, OcpProblem), SnapshotError> {
    let problem = snapshot.to_problem(&kernels)?;
    let mut solver = SqpSolver::new(kernels, snapshot.settings)?;
    solver.set_initial_guess(&snapshot.guess_x, &snapshot.guess_u)?;
    solver.solve(&problem)?;
    Ok((solver, problem))
}
