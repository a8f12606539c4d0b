//! One transfer through its stages, the one sequence every front end runs: `transfer`,
//! `batch`, the app's solver worker, `evaluate` and `bench`. Prepare (analysis,
//! correspondence, the problem), solve from the initial guess or warm from an earlier
//! solution (streaming each iterate to a callback that may stop it), synthesise Q_B'
//! with its feet planted and check that it moves, then report.
//!
//! ```
//! use motion_engine::{demo, job::Transfer};
//! use std::ops::ControlFlow;
//!
//! let request = demo::case_request("dog-march").unwrap();
//! let transfer = Transfer::prepare(&request).unwrap();
//! let solved = transfer.solve(None, |_| ControlFlow::Continue(())).unwrap();
//! let report = transfer.report(&solved);
//! assert!(report.converged && solved.clip.frame_count() > 1);
//! ```

pub use crate::pipeline::Solved;
use crate::pipeline::{self, PipelineError, Prepared, TransferRequest};
use crate::report::{self, TransferReport};
use crate::transfer::{Coordinations, Iterate};
use std::ops::ControlFlow;
use std::sync::Arc;

/// A prepared transfer: what the panels read (`prepared`), and the stages after it.
pub struct Transfer {
    prepared: Arc<Prepared>,
}

impl Transfer {
    /// Analysis, correspondence and the problem (`pipeline::prepare`).
    pub fn prepare(request: &TransferRequest) -> Result<Transfer, PipelineError> {
        Ok(Transfer {
            prepared: Arc::new(pipeline::prepare(request)?),
        })
    }

    /// What was prepared.
    pub fn prepared(&self) -> &Prepared {
        &self.prepared
    }

    /// The prepared problem, shared (a preview thread synthesises iterates from it).
    pub fn shared(&self) -> Arc<Prepared> {
        self.prepared.clone()
    }

    /// Solves (warm from `warm` when it fits), synthesises Q_B' and checks it
    /// (`pipeline::solve_prepared`).
    pub fn solve(
        &self,
        warm: Option<Coordinations>,
        progress: impl FnMut(&Iterate) -> ControlFlow<()>,
    ) -> Result<Solved, PipelineError> {
        pipeline::solve_prepared(&self.prepared, warm, progress)
    }

    /// The report (ALGORITHM.md §7 and the quality section) of `solved`, with the
    /// stages' times: prepare's, and the solve's.
    pub fn report(&self, solved: &Solved) -> TransferReport {
        let mut timings = self.prepared.timings;
        timings.solve = solved.total_secs;
        report::build(&self.prepared, &solved.result, &solved.clip, timings)
    }
}
