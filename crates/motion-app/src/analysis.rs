//! What the eigenmotion panel shows, computed once per prepared problem with the
//! core's PCA: the leading eigenmotion curves of A, A' and B (marker space, paper §2.1),
//! their explained variance, and in aligned mode B's curves turned into A's components.

use motion_engine::correspondence::eigen::alignment;
use motion_engine::correspondence::structure::{BodyStructure, Chain, Part};
use motion_engine::correspondence::{CorrespondenceMode, CorrespondenceSettings, MotionSide};
use motion_engine::pca::Pca;
use motion_engine::pipeline::Prepared;

/// Curves shown per character.
pub const SHOWN_COMPONENTS: usize = 3;

pub struct EigenSeries {
    pub name: String,
    pub fps: f64,
    /// One curve per leading component: eigenmotion value per frame.
    pub curves: Vec<Vec<f64>>,
    /// Share of the variance per component (all of them, for the bars).
    pub explained: Vec<f64>,
}

pub struct EigenView {
    pub series: Vec<EigenSeries>,
    /// L, the components the transfer uses (of A').
    pub components: usize,
    /// Per joint of A, its body part, and of B the part of A it follows (the part
    /// map), for the viewport's colours.
    pub body_parts: BodyParts,
}

/// The structural decomposition of both characters (spine, limb pairs, appendages) as
/// the correspondence finds it, per joint. B has none without an example motion.
#[derive(Default)]
pub struct BodyParts {
    pub source: Vec<Option<Part>>,
    pub target: Vec<Option<Part>>,
    /// A's chains by id, with their joints in words: what a chain of B can be set to
    /// follow (the part map's chooser).
    pub source_chains: Vec<(String, String)>,
}

impl BodyParts {
    pub fn new(p: &Prepared) -> BodyParts {
        let parts = |c: &motion_engine::character::Character, markers: &nalgebra::DMatrix<f64>| {
            let s = BodyStructure::new(c, markers);
            joint_parts(&c.skeleton, &c.markers, &s.marker_parts)
        };
        let target = match &p.target_analysis() {
            Some(b) => parts(p.target(), &b.markers),
            None => standing_markers(p)
                .map(|m| parts(p.target(), &m))
                .unwrap_or_default(),
        };
        let source = BodyStructure::new(p.source(), &p.source_analysis().markers);
        BodyParts {
            source: joint_parts(
                &p.source().skeleton,
                &p.source().markers,
                &source.marker_parts,
            ),
            source_chains: motion_engine::correspondence::parts::chain_ids(p.source(), &source),
            target: target
                .into_iter()
                .map(|part| part.map(|part| followed_part(p, part)))
                .collect(),
        }
    }
}

/// The part of A that B's `part` follows in the part map, so that B is coloured as the
/// limb of A it moves like (a swapped pair shows swapped); a chain that follows nothing
/// of A (a tail, an unassigned limb) is coloured as an appendage.
fn followed_part(p: &Prepared, part: Part) -> Part {
    let unassigned = Part::Appendage { index: 0, s: 0.0 };
    let chain = Chain::of(part);
    let Some(row) = p.part_map().iter().find(|r| r.target == chain.id()) else {
        return part;
    };
    match row.source.as_deref().and_then(Chain::parse) {
        Some(source) => chain_part(source),
        None => unassigned,
    }
}

/// A chain as a part at its start (for its colour).
pub fn chain_part(chain: Chain) -> Part {
    match chain {
        Chain::Spine => Part::Spine { s: 0.0 },
        Chain::Limb { pair, side } => Part::Limb { pair, side, s: 0.0 },
        Chain::Appendage { index } => Part::Appendage { index, s: 0.0 },
    }
}

/// B's markers standing still in its clip's first pose (two frames of it, as the
/// analysis needs): a target without example motion (the spider) still has body
/// parts, which come from the rest pose first.
fn standing_markers(p: &Prepared) -> Option<nalgebra::DMatrix<f64>> {
    let mut clip = p.target_clip().clone();
    let first = clip.poses.first()?.clone();
    clip.poses = vec![first.clone(), first];
    p.target().analyze(&clip).ok().map(|a| a.markers)
}

fn series(name: &str, pca: &Pca, rows: Option<&nalgebra::DMatrix<f64>>, fps: f64) -> EigenSeries {
    let n = rows.unwrap_or(&pca.eigenmotion);
    let shown = SHOWN_COMPONENTS.min(n.nrows());
    EigenSeries {
        name: name.to_owned(),
        fps,
        curves: (0..shown)
            .map(|r| n.row(r).iter().copied().collect())
            .collect(),
        explained: pca.explained(),
    }
}

impl EigenView {
    /// The view of `p`, prepared with the correspondence `settings` (whose aligned mode
    /// fits with the same component count).
    pub fn new(p: &Prepared, settings: &CorrespondenceSettings) -> EigenView {
        let a = p.source_analysis();
        let pa = Pca::new(&a.markers);
        let pn = Pca::new(&p.source_new_analysis().markers);
        let mut out = vec![
            series("A", &pa, None, a.fps),
            series("A'", &pn, None, p.source_new_analysis().fps),
        ];
        if let Some(b) = &p.target_analysis() {
            let pb = Pca::new(&b.markers);
            out.push(series("B", &pb, None, b.fps));
            if settings.mode == CorrespondenceMode::Aligned {
                let side = |c, m, fps| MotionSide {
                    character: c,
                    markers: m,
                    fps,
                };
                let al = alignment(
                    &side(p.source(), &a.markers, a.fps),
                    &side(p.target(), &b.markers, b.fps),
                    settings,
                );
                if let Some(al) = al {
                    let rows = al.b_in_a_components();
                    out.push(series("B aligned to A", &pb, Some(&rows), b.fps));
                }
            }
        }
        EigenView {
            series: out,
            components: p.problem().components(),
            body_parts: BodyParts::new(p),
        }
    }
}

/// Each joint's body part: the part of a marker on it, else its parent's.
fn joint_parts(
    skeleton: &motion_engine::skeleton::Skeleton,
    markers: &motion_engine::markers::MarkerSet,
    marker_parts: &[Part],
) -> Vec<Option<Part>> {
    let mut parts = vec![None; skeleton.len()];
    for (m, part) in markers.markers.iter().zip(marker_parts) {
        if let Some(p) = parts.get_mut(m.joint) {
            if p.is_none() || matches!(m.kind, motion_engine::markers::MarkerKind::Joint) {
                *p = Some(*part);
            }
        }
    }
    // Parents come before their children in every skeleton the importers build.
    for j in 0..skeleton.len() {
        if parts[j].is_none() {
            parts[j] = skeleton.joints[j]
                .parent
                .and_then(|p| parts.get(p).copied().flatten());
        }
    }
    parts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_target_without_example_motion_gets_its_parts_from_its_standing_pose() {
        let request = motion_engine::demo::case_request("spider-walk").expect("demo case");
        assert!(!request.target_has_example);
        let prepared = motion_engine::pipeline::prepare(&request).expect("prepared");
        let parts = BodyParts::new(&prepared);
        assert_eq!(parts.target.len(), prepared.target().skeleton.len());
        let limbs: std::collections::BTreeSet<(usize, i8)> = parts
            .target
            .iter()
            .filter_map(|p| match p {
                Some(Part::Limb { pair, side, .. }) => Some((*pair, *side)),
                _ => None,
            })
            .collect();
        // Eight legs: four mirrored pairs, both sides of each.
        assert_eq!(limbs.len(), 8, "limbs found: {limbs:?}");
    }
}
