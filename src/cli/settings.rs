//! The pipeline settings as flags, and how they resolve: `--reference` picks the
//! preset (`PipelineSettings::reference`), then every flag given overrides it, in
//! whatever order the flags came.

use clap::{Args, ValueEnum};
use motion_engine::correspondence::CorrespondenceMode;
use motion_engine::locomotion::retime::Retiming;
use motion_engine::locomotion::{RootMotion, Travel};
use motion_engine::pipeline::PipelineSettings;
use motion_engine::transfer::LinearSolver;

/// How markers are matched (`--mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// Body structure first (limb pairs, spine, appendages), then motion: the default.
    Structural,
    /// The paper's eigenmotion matching (ALGORITHM.md §4).
    Paper,
    /// Eigenmotions of B turned into A's components before matching.
    Aligned,
}

impl From<ModeArg> for CorrespondenceMode {
    fn from(m: ModeArg) -> Self {
        match m {
            ModeArg::Structural => CorrespondenceMode::Structural,
            ModeArg::Paper => CorrespondenceMode::Paper,
            ModeArg::Aligned => CorrespondenceMode::Aligned,
        }
    }
}

/// When B' steps (`--retiming`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum RetimingArg {
    /// B' steps at B's cadence × cadence(A')/cadence(A) over A''s duration (default).
    KeepDuration,
    /// Keep A''s number of strides (the clip gets shorter or longer).
    KeepSteps,
    /// The paper's timing: frame t of B' is frame t of A'.
    FrameByFrame,
}

impl From<RetimingArg> for Retiming {
    fn from(r: RetimingArg) -> Self {
        match r {
            RetimingArg::KeepDuration => Retiming::KeepDuration,
            RetimingArg::KeepSteps => Retiming::KeepSteps,
            RetimingArg::FrameByFrame => Retiming::FrameByFrame,
        }
    }
}

/// The gain of a match (`--gains`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum GainsArg {
    /// One gain per match, rms(B)/rms(A) (ALGORITHM.md §4, the paper's).
    Scalar,
    /// On each axis of the travel frame, at most the match's gain (default).
    PerAxis,
}

impl From<GainsArg> for motion_engine::pipeline::Gains {
    fn from(g: GainsArg) -> Self {
        match g {
            GainsArg::Scalar => motion_engine::pipeline::Gains::Scalar,
            GainsArg::PerAxis => motion_engine::pipeline::Gains::PerAxis,
        }
    }
}

/// Where B' goes (`--travel`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TravelArg {
    /// speed(B) × speed(A')/speed(A), turning as A' turns, in place when A' is (default).
    Analogy,
    /// ALGORITHM.md §6's rule.
    Reference,
}

impl From<TravelArg> for Travel {
    fn from(t: TravelArg) -> Self {
        match t {
            TravelArg::Analogy => Travel::Analogy,
            TravelArg::Reference => Travel::Reference,
        }
    }
}

/// The linear algebra of a solver step (`--linear-solver`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SolverArg {
    /// Direct on small problems, iterative on large ones (default).
    Auto,
    /// Matrix-free preconditioned conjugate gradients: memory linear in frames.
    Iterative,
    /// Form and factor the normal matrix on the skeleton's block structure: exact steps.
    Direct,
    /// The direct solver with a dense factor: cubic in the unknowns (as before the
    /// block-sparse factor).
    DirectDense,
}

impl From<SolverArg> for LinearSolver {
    fn from(s: SolverArg) -> Self {
        match s {
            SolverArg::Auto => LinearSolver::Auto,
            SolverArg::Iterative => LinearSolver::Iterative,
            SolverArg::Direct => LinearSolver::Direct,
            SolverArg::DirectDense => LinearSolver::DirectDense,
        }
    }
}

/// The correspondence flags `correspond` and `transfer` share.
#[derive(Clone, Debug, Default, Args)]
pub struct CorrespondenceArgs {
    /// Correspondence mode.
    #[arg(long, value_enum, value_name = "MODE")]
    pub mode: Option<ModeArg>,
    /// Minimum match score (default: 0.85 in paper/aligned mode, 0 in structural).
    #[arg(long, value_name = "S", value_parser = finite)]
    pub threshold: Option<f64>,
    /// Body parts mapped by hand, a JSON list of {target, source}: B's chain (limb0.R,
    /// spine, appendage0, or a joint on it) follows A's chain, or none (`source` null).
    /// Each overrides the automatic map for its chain (structural mode).
    #[arg(long, value_name = "parts.json")]
    pub part_map: Option<std::path::PathBuf>,
}

impl CorrespondenceArgs {
    /// Reads `--part-map` into `settings` (it needs structural mode).
    pub fn read_part_map(&self, settings: &mut PipelineSettings) -> anyhow::Result<()> {
        let Some(path) = &self.part_map else {
            return Ok(());
        };
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("--part-map {}: {e}", path.display()))?;
        settings.correspondence.part_map = serde_json::from_str(&text).map_err(|e| {
            anyhow::anyhow!(
                "--part-map {}: not a JSON list of {{\"target\": \"limb0.R\", \"source\": \"limb0.L\"}} ({e})",
                path.display()
            )
        })?;
        if settings.correspondence.mode != CorrespondenceMode::Structural {
            anyhow::bail!(
                "--part-map maps body parts, which only structural mode has (not {} mode)",
                settings.correspondence.mode.name()
            );
        }
        Ok(())
    }

    /// Applies the flags that were given onto `settings`.
    pub fn apply(&self, settings: &mut PipelineSettings) {
        if let Some(m) = self.mode {
            settings.correspondence.mode = m.into();
        }
        if let Some(t) = self.threshold {
            settings.correspondence.threshold = Some(t);
        }
    }
}

/// The transfer's settings as flags.
#[derive(Clone, Debug, Default, Args)]
pub struct TransferSettingsArgs {
    /// Start from the paper's formulation as ALGORITHM.md fixes it (paper
    /// correspondence, no mean-shift term, w_pose 100, w_reg 1e-3, frame-by-frame
    /// timing, the §6 root speed, no foot planting); the other flags given override it,
    /// in any order.
    #[arg(long)]
    pub reference: bool,
    #[command(flatten)]
    pub correspondence: CorrespondenceArgs,
    /// Components L of the eigen analysis (default: ALGORITHM.md §3's rule on A').
    #[arg(long, value_name = "L", value_parser = clap::value_parser!(u32).range(1..))]
    pub components: Option<u32>,
    /// Let the columns of F drift from orthogonal (they are kept orthogonal by default).
    #[arg(long)]
    pub no_orthogonal: bool,
    /// Do not pin B''s feet in contact to the floor along its path.
    #[arg(long)]
    pub no_foot_planting: bool,
    /// Hold the joints no A marker drives (a tail, ears) at B's mean pose, as the
    /// reference does, instead of playing B's own motion on them.
    #[arg(long)]
    pub hold_undriven: bool,
    /// Weight W of the mean-shift analogy term (0 drops it, as the paper has none).
    #[arg(long, value_name = "W", value_parser = finite)]
    pub mean_shift: Option<f64>,
    /// Weight W of the prior that holds B''s mean pose near B's own (default 10).
    #[arg(long, value_name = "W", value_parser = finite)]
    pub mean_prior: Option<f64>,
    /// F's regulariser per DOF from B's own motion: a DOF B moves less than its median
    /// DOF weighs up to X times w_reg (default off, as ALGORITHM.md §5).
    #[arg(long, value_name = "X", value_parser = finite)]
    pub reg_from_target: Option<f64>,
    /// When B' steps.
    #[arg(long, value_enum, value_name = "TIMING")]
    pub retiming: Option<RetimingArg>,
    /// Where B' goes.
    #[arg(long, value_enum, value_name = "RULE")]
    pub travel: Option<TravelArg>,
    /// Hold every rotational DOF of B' within B's own range plus a margin.
    #[arg(long)]
    pub joint_limits: bool,
    /// How much larger a B marker moves than its A marker: per axis of the travel
    /// frame (default) or one gain per match (the reference).
    #[arg(long, value_enum, value_name = "GAINS")]
    pub gains: Option<GainsArg>,
    /// B''s root carries its travel (root motion), even when B's own walk is in place.
    #[arg(long, conflicts_with = "in_place")]
    pub root_motion: bool,
    /// B' stays in place (its stance feet sweep at the analogy's speed, which the
    /// report gives), even when B's own walk travels. By default B' is in place when B
    /// (or A') is.
    #[arg(long)]
    pub in_place: bool,
    /// The linear algebra of a solver step.
    #[arg(long, value_enum, value_name = "SOLVER")]
    pub linear_solver: Option<SolverArg>,
    /// Frames sampled for the solver's Hessian model (0: every frame).
    #[arg(long, value_name = "N")]
    pub hessian_frames: Option<usize>,
}

impl TransferSettingsArgs {
    /// The settings these flags ask for: the preset, then each flag given.
    pub fn resolve(&self) -> PipelineSettings {
        let mut s = if self.reference {
            PipelineSettings::reference()
        } else {
            PipelineSettings::default()
        };
        self.correspondence.apply(&mut s);
        if let Some(l) = self.components {
            s.components = Some(l as usize);
        }
        if self.no_orthogonal {
            s.transfer.orthogonal = false;
        }
        if self.no_foot_planting {
            s.foot_planting = false;
        }
        if self.hold_undriven {
            s.unseen_from_b = false;
        }
        if let Some(w) = self.mean_shift {
            s.transfer.w_mean_shift = w;
        }
        if let Some(w) = self.mean_prior {
            s.transfer.w_mean = w;
        }
        if let Some(x) = self.reg_from_target {
            s.transfer.reg_from_target = x;
        }
        if let Some(r) = self.retiming {
            s.retiming = r.into();
        }
        if let Some(t) = self.travel {
            s.travel = t.into();
        }
        if self.joint_limits {
            s.joint_limits = true;
        }
        if let Some(g) = self.gains {
            s.gains = g.into();
        }
        if self.root_motion {
            s.root_motion = RootMotion::Travel;
        }
        if self.in_place {
            s.root_motion = RootMotion::InPlace;
        }
        if let Some(l) = self.linear_solver {
            s.transfer.linear_solver = l.into();
        }
        if let Some(n) = self.hessian_frames {
            s.transfer.hessian_frames = n;
        }
        s
    }
}

/// A finite number.
pub fn finite(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(format!("expected a number, found '{s}'")),
    }
}

/// A positive finite number.
pub fn positive(s: &str) -> Result<f64, String> {
    match finite(s)? {
        x if x > 0.0 => Ok(x),
        _ => Err(format!("expected a number above 0, found '{s}'")),
    }
}

/// `START:END` in seconds, 0 ≤ START < END.
pub fn time_range(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("expected START:END in seconds, found '{s}'"))?;
    let (a, b) = (finite(a)?, finite(b)?);
    if !(b > a && a >= 0.0) {
        return Err(format!("expected 0 ≤ START < END, found '{s}'"));
    }
    Ok((a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_override_the_reference_preset() {
        let mut a = TransferSettingsArgs {
            reference: true,
            ..Default::default()
        };
        assert_eq!(a.resolve(), PipelineSettings::reference());
        a.correspondence.mode = Some(ModeArg::Structural);
        a.mean_shift = Some(0.5);
        let s = a.resolve();
        assert_eq!(s.correspondence.mode, CorrespondenceMode::Structural);
        assert_eq!(s.transfer.w_mean_shift, 0.5);
        // The rest of the preset stays.
        assert_eq!(
            s.transfer.w_pose,
            PipelineSettings::reference().transfer.w_pose
        );
        assert!(!s.foot_planting);
        assert!(!s.unseen_from_b);
        let held = TransferSettingsArgs {
            hold_undriven: true,
            ..Default::default()
        };
        assert!(!held.resolve().unseen_from_b);
        assert!(TransferSettingsArgs::default().resolve().unseen_from_b);
    }

    #[test]
    fn ranges_and_numbers_are_checked() {
        assert_eq!(time_range("1.6:9.4"), Ok((1.6, 9.4)));
        assert!(time_range("9:1").is_err());
        assert!(time_range("-1:2").is_err());
        assert!(time_range("1.6").is_err());
        assert!(finite("inf").is_err());
        assert!(positive("0").is_err());
    }
}
