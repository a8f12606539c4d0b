//! Correspondence between the markers of two characters (paper §2.1, ALGORITHM.md §4).
//!
//! Three automatic modes: `Paper` (the reference: eigenvector directions compared
//! component by component), `Aligned` (B's eigenmotion first aligned to A's over one
//! gait period), and `Structural` (the default: body parts found from each skeleton's
//! topology and travel-frame geometry, then markers matched along matched chains and
//! scored by how alike they move; see `structure.rs` and the README for the
//! measurements behind the choice). Manual pairs override automatic ones.

pub mod eigen;
pub mod parts;
pub mod structure;

use crate::character::Character;
use crate::markers::MarkerSet;
use crate::pca::ComponentRule;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// Gains are capped here (ALGORITHM.md §4).
pub const MAX_GAIN: f64 = 3.0;

/// How B's markers are matched to A's (ALGORITHM.md §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum CorrespondenceMode {
    /// Jain & Liu as specified in ALGORITHM.md §4.
    Paper,
    /// Eigenmotion aligned by orthogonal Procrustes over one gait period.
    Aligned,
    /// Body-part structure first, then motion similarity (the measured best).
    #[default]
    Structural,
}

impl CorrespondenceMode {
    /// The mode of its `name`; `None` for any other word.
    pub fn parse(s: &str) -> Option<CorrespondenceMode> {
        match s {
            "paper" => Some(CorrespondenceMode::Paper),
            "aligned" => Some(CorrespondenceMode::Aligned),
            "structural" => Some(CorrespondenceMode::Structural),
            _ => None,
        }
    }

    /// The mode's name, as the command line and the files spell it.
    pub fn name(self) -> &'static str {
        match self {
            CorrespondenceMode::Paper => "paper",
            CorrespondenceMode::Aligned => "aligned",
            CorrespondenceMode::Structural => "structural",
        }
    }

    /// The score a match needs in this mode (ALGORITHM.md §4: τ = 0.85 for the
    /// eigenvector modes; the structural score is a direction similarity in [0, 1]).
    pub fn default_threshold(self) -> f64 {
        match self {
            CorrespondenceMode::Paper | CorrespondenceMode::Aligned => 0.85,
            CorrespondenceMode::Structural => 0.0,
        }
    }
}

/// The correspondence settings (ALGORITHM.md §4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CorrespondenceSettings {
    /// How markers are matched.
    pub mode: CorrespondenceMode,
    /// Minimum score; the mode's default when `None`.
    pub threshold: Option<f64>,
    /// How many eigenmotion components are compared.
    pub components: ComponentRule,
    /// Markers moving less than this share of their character's mean energy are not
    /// matched (ALGORITHM.md §4).
    pub min_energy_fraction: f64,
    /// Target markers whose automatic match the animator deleted; a manual pair for
    /// the same marker still applies.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub excluded_targets: Vec<String>,
    /// Body parts mapped by hand (`--part-map`): each overrides the structural map for
    /// its target chain (structural mode).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub part_map: Vec<parts::PartOverride>,
}

impl Default for CorrespondenceSettings {
    fn default() -> Self {
        CorrespondenceSettings {
            mode: CorrespondenceMode::default(),
            threshold: None,
            components: ComponentRule::default(),
            min_energy_fraction: 0.01,
            excluded_targets: Vec::new(),
            part_map: Vec::new(),
        }
    }
}

impl CorrespondenceSettings {
    /// The score a match needs: `threshold`, else the mode's default.
    pub fn threshold(&self) -> f64 {
        self.threshold.unwrap_or(self.mode.default_threshold())
    }
}

/// One matched pair: B's marker follows A's marker, signed and scaled.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Match {
    /// B's marker (index into its `MarkerSet`).
    pub target_marker: usize,
    /// A's marker it follows.
    pub source_marker: usize,
    /// Match score (the mode's similarity; 1 for a manual pair).
    pub score: f64,
    /// +1 or −1: whether B's marker moves with A's or mirrored.
    pub sign: f64,
    /// Scale from A's marker motion to B's (capped at `MAX_GAIN`).
    pub gain: f64,
    /// Given by the user rather than found.
    pub manual: bool,
}

/// Which markers of B follow which of A.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Correspondence {
    /// The matches, at most one per target marker.
    pub matches: Vec<Match>,
}

/// A manual pair as written in `pairs.json`: marker names, optional sign and gain.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ManualPair {
    /// B's marker name (JOINT, JOINT.end or PARENT~CHILD).
    pub target: String,
    /// A's marker name.
    pub source: String,
    /// +1 or −1 (default +1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sign: Option<f64>,
    /// Scale from A's marker motion to B's (default: from the two markers' motion).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain: Option<f64>,
}

/// Why the correspondence could not be formed.
#[derive(Debug, thiserror::Error)]
pub enum CorrespondenceError {
    /// A pair names a marker B does not have.
    #[error("pair {index}: the target has no marker named '{name}' (markers are joint names, JOINT.end and PARENT~CHILD)")]
    UnknownTarget {
        /// The pair's index in the list.
        index: usize,
        /// The marker name it gives.
        name: String,
    },
    /// A pair names a marker A does not have.
    #[error("pair {index}: the source has no marker named '{name}'")]
    UnknownSource {
        /// The pair's index in the list.
        index: usize,
        /// The marker name it gives.
        name: String,
    },
    /// A part-map entry names a part or joint the character does not have.
    #[error("part map entry {index}: {message}")]
    UnknownPart {
        /// The entry's index in the map.
        index: usize,
        /// What it names and what the character has.
        message: String,
    },
    /// A pair's sign or gain cannot be used.
    #[error("pair {index}: {message}")]
    BadValue {
        /// The pair's index in the list.
        index: usize,
        /// What is wrong with its sign or gain.
        message: String,
    },
}

/// One character's side of the analysis: its markers over its example clip.
pub struct MotionSide<'a> {
    /// The character.
    pub character: &'a Character,
    /// Travel-frame markers / h, 3m × K.
    pub markers: &'a DMatrix<f64>,
    /// Frame rate of the markers.
    pub fps: f64,
}

impl MotionSide<'_> {
    /// Centred marker trajectories.
    pub fn centred(&self) -> DMatrix<f64> {
        let mean = self.markers.column_mean();
        let mut x = self.markers.clone();
        for mut c in x.column_iter_mut() {
            c -= &mean;
        }
        x
    }
}

/// Mean squared displacement of each marker about its mean.
pub fn marker_energy(centred: &DMatrix<f64>) -> Vec<f64> {
    let m = centred.nrows() / 3;
    let k = centred.ncols().max(1) as f64;
    (0..m)
        .map(|i| centred.rows(3 * i, 3).iter().map(|v| v * v).sum::<f64>() / k)
        .collect()
}

/// Markers moving with more than `fraction` of the mean energy.
pub fn moving_markers(energy: &[f64], fraction: f64) -> Vec<bool> {
    let mean = energy.iter().sum::<f64>() / energy.len().max(1) as f64;
    energy
        .iter()
        .map(|&e| e > fraction * mean && e > 0.0)
        .collect()
}

/// ρ = rms(B marker) / rms(A marker), capped (ALGORITHM.md §4).
pub fn gain(energy_b: f64, energy_a: f64) -> f64 {
    if energy_a <= 0.0 {
        return 1.0;
    }
    (energy_b / energy_a).sqrt().min(MAX_GAIN)
}

/// Automatic correspondence in the chosen mode.
pub fn automatic(
    a: &MotionSide,
    b: &MotionSide,
    settings: &CorrespondenceSettings,
) -> Correspondence {
    let mut c = match settings.mode {
        CorrespondenceMode::Paper => eigen::paper(a, b, settings),
        CorrespondenceMode::Aligned => eigen::aligned(a, b, settings),
        CorrespondenceMode::Structural => {
            let overrides = if settings.part_map.is_empty() {
                Vec::new()
            } else {
                let sa = structure::BodyStructure::new(a.character, a.markers);
                let sb = structure::BodyStructure::new(b.character, b.markers);
                // Checked before (`pipeline::correspond` refuses a map naming what
                // the characters lack).
                parts::resolve(a.character, &sa, b.character, &sb, &settings.part_map)
                    .unwrap_or_default()
            };
            structure::structural(a, b, settings, &overrides)
        }
    };
    let tau = settings.threshold();
    let excluded = |m: &Match| {
        let name = &b.character.markers.markers[m.target_marker].name;
        settings.excluded_targets.iter().any(|e| e == name)
    };
    c.matches.retain(|m| m.score >= tau && !excluded(m));
    c.matches.sort_by_key(|m| m.target_marker);
    c
}

/// Default gain of a manual pair: ratio of the markers' rest distances from their body
/// roots, in units of h (ALGORITHM.md §4).
fn manual_gain(a: &Character, source: usize, b: &Character, target: usize) -> f64 {
    let reach = |c: &Character, marker: usize| {
        let world = c.skeleton.world_transforms(&c.skeleton.rest_pose());
        let p = c.markers.positions(&world)[marker];
        (p - world[c.body_root].position).length() / c.example_scale
    };
    let ra = reach(a, source);
    if ra < 1e-9 {
        1.0
    } else {
        (reach(b, target) / ra).min(MAX_GAIN)
    }
}

fn find_marker(set: &MarkerSet, name: &str) -> Option<usize> {
    set.find(name)
}

/// Manual pairs replace automatic matches of the same target marker.
pub fn with_manual_pairs(
    automatic: Correspondence,
    pairs: &[ManualPair],
    a: &Character,
    b: &Character,
) -> Result<Correspondence, CorrespondenceError> {
    let mut manual = Vec::with_capacity(pairs.len());
    for (index, p) in pairs.iter().enumerate() {
        let target = find_marker(&b.markers, &p.target).ok_or_else(|| {
            CorrespondenceError::UnknownTarget {
                index,
                name: p.target.clone(),
            }
        })?;
        let source = find_marker(&a.markers, &p.source).ok_or_else(|| {
            CorrespondenceError::UnknownSource {
                index,
                name: p.source.clone(),
            }
        })?;
        let sign = p.sign.unwrap_or(1.0);
        if !sign.is_finite() || sign == 0.0 {
            return Err(CorrespondenceError::BadValue {
                index,
                message: format!("sign must be +1 or -1, found {sign}"),
            });
        }
        let gain = match p.gain {
            Some(g) if g.is_finite() && g >= 0.0 => g,
            Some(g) => {
                return Err(CorrespondenceError::BadValue {
                    index,
                    message: format!("gain must be a finite number ≥ 0, found {g}"),
                })
            }
            None => manual_gain(a, source, b, target),
        };
        manual.push(Match {
            target_marker: target,
            source_marker: source,
            score: 1.0,
            sign: sign.signum(),
            gain,
            manual: true,
        });
    }
    let mut matches: Vec<Match> = automatic
        .matches
        .into_iter()
        .filter(|m| !manual.iter().any(|p| p.target_marker == m.target_marker))
        .collect();
    matches.extend(manual);
    matches.sort_by_key(|m| m.target_marker);
    Ok(Correspondence { matches })
}
