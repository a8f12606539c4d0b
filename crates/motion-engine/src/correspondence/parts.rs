//! The body-part map: which chain of A (spine, limb pair and side, appendage) each chain
//! of B follows, how sure the structural correspondence is of it, and the animator's
//! overrides (`--part-map parts.json`). Chains are named by their place in the body's
//! structure, never by joint names: `spine`, `limb0.R` (the first limb pair in
//! attachment order, on the body's right), `limb1.L`, `appendage0`. An override may
//! name a chain by id or by any joint on it.

pub use super::structure::Chain;
use super::structure::{counterpart, BodyStructure};
use super::{Correspondence, CorrespondenceError};
use crate::character::Character;
use serde::{Deserialize, Serialize};

/// One hand-made entry of the part map, as `parts.json` holds it: B's chain (an id or a
/// joint on it) follows A's chain (an id or a joint on it), or nothing (`source` null
/// or `"none"`: the chain is left unmatched, as a tail A has no counterpart for).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PartOverride {
    /// B's chain: `limb0.R`, `spine`, `appendage0`, or a joint name on it.
    pub target: String,
    /// A's chain, the same way; `None` or `"none"` unassigns it.
    #[serde(default)]
    pub source: Option<String>,
}

/// The chains of one character, each with its joints in order from the body outward.
pub fn chains(structure: &BodyStructure) -> Vec<(Chain, Vec<usize>)> {
    let mut out: Vec<(Chain, Vec<usize>)> = Vec::new();
    for (j, part) in structure.joint_parts.iter().enumerate() {
        let Some(part) = part else { continue };
        // The spine's small branches (fingers on a short hand, ears) are on the spine
        // chain, but the chain is named by its own joints.
        let chain = Chain::of(*part);
        if chain == Chain::Spine && !structure.spine.contains(&j) {
            continue;
        }
        match out.iter_mut().find(|(c, _)| *c == chain) {
            Some((_, joints)) => joints.push(j),
            None => out.push((chain, vec![j])),
        }
    }
    out.sort_by_key(|(c, _)| *c);
    out
}

fn chain_named(
    character: &Character,
    structure: &BodyStructure,
    name: &str,
) -> Result<Chain, String> {
    if let Some(c) = Chain::parse(name) {
        let known = chains(structure).iter().any(|(k, _)| *k == c);
        return if known {
            Ok(c)
        } else {
            Err(format!(
                "'{name}' is not a chain of it (it has {})",
                chain_list(structure)
            ))
        };
    }
    let joint = character
        .skeleton
        .joints
        .iter()
        .position(|j| j.name == name)
        .ok_or_else(|| {
            format!(
                "'{name}' is neither a chain ({}) nor a joint of it",
                chain_list(structure)
            )
        })?;
    structure.joint_parts[joint]
        .map(Chain::of)
        .ok_or_else(|| format!("joint '{name}' is outside the body (a control or container)"))
}

fn chain_list(structure: &BodyStructure) -> String {
    chains(structure)
        .iter()
        .map(|(c, _)| c.id())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The overrides as (B chain, A chain or none), each checked against the characters.
pub fn resolve(
    a: &Character,
    sa: &BodyStructure,
    b: &Character,
    sb: &BodyStructure,
    overrides: &[PartOverride],
) -> Result<Vec<(Chain, Option<Chain>)>, CorrespondenceError> {
    overrides
        .iter()
        .enumerate()
        .map(|(index, o)| {
            let bad = |who: &str, message: String| CorrespondenceError::UnknownPart {
                index,
                message: format!("{who}: {message}"),
            };
            let target = chain_named(b, sb, &o.target).map_err(|e| bad("the target", e))?;
            let source = match o.source.as_deref() {
                None => None,
                Some(s) if s.trim().eq_ignore_ascii_case("none") || s.trim().is_empty() => None,
                Some(s) => Some(chain_named(a, sa, s).map_err(|e| bad("the source", e))?),
            };
            Ok((target, source))
        })
        .collect()
}

/// A part map's confidence below this is doubtful: the CLI and the report name it.
pub const DOUBTFUL: f64 = 0.6;

/// One line of the body-part map.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PartPairing {
    /// B's chain id.
    pub target: String,
    /// B's chain, first joint to last.
    pub target_joints: String,
    /// A's chain id it follows (absent: unmatched).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// A's chain, first joint to last.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub source_joints: Option<String>,
    /// How sure the map is, in [0, 1]: the weakest of the side cues (A's and B's, for
    /// limbs), how clearly each pair sits left and right, how the pair counts agree,
    /// and how alike the matched markers move.
    pub confidence: f64,
    /// Given by hand (`--part-map`).
    pub manual: bool,
    /// B markers on the chain matched.
    pub markers_matched: usize,
    /// Why it is doubtful, one phrase each (empty when sure).
    pub doubts: Vec<String>,
}

fn span(character: &Character, joints: &[usize]) -> String {
    let name = |j: usize| character.skeleton.joints[j].name.as_str();
    match (joints.first(), joints.last()) {
        (Some(&f), Some(&l)) if f != l => {
            format!("{} … {} ({} joints)", name(f), name(l), joints.len())
        }
        (Some(&f), _) => name(f).to_string(),
        _ => String::new(),
    }
}

/// The chains of a character by the ids the part map uses (`spine`, `limb0.R`, …),
/// each with its joints in words ("Hips … Head (6 joints)").
pub fn chain_ids(character: &Character, structure: &BodyStructure) -> Vec<(String, String)> {
    chains(structure)
        .into_iter()
        .map(|(chain, joints)| (chain.id(), span(character, &joints)))
        .collect()
}

/// The body-part map of a structural correspondence `c`: every chain of B, the chain
/// of A it follows, and its confidence.
pub fn part_map(
    a: &Character,
    sa: &BodyStructure,
    b: &Character,
    sb: &BodyStructure,
    c: &Correspondence,
    overrides: &[(Chain, Option<Chain>)],
) -> Vec<PartPairing> {
    let a_chains = chains(sa);
    chains(sb)
        .into_iter()
        .map(|(chain, joints)| {
            let manual = overrides.iter().find(|(t, _)| *t == chain);
            let source = match manual {
                Some((_, s)) => *s,
                None => counterpart(
                    chain.part(),
                    sa.limb_pairs.len(),
                    sb.limb_pairs.len(),
                    sa.appendages.len(),
                )
                .map(Chain::of),
            };
            let on_chain: Vec<&super::Match> = c
                .matches
                .iter()
                .filter(|m| Chain::of(sb.marker_parts[m.target_marker]) == chain)
                .collect();
            let similarity = if on_chain.is_empty() {
                0.0
            } else {
                on_chain.iter().map(|m| m.score).sum::<f64>() / on_chain.len() as f64
            };
            let mut doubts = Vec::new();
            let mut confidence = 1.0f64;
            if let (Chain::Limb { pair, .. }, Some(Chain::Limb { pair: ap, .. })) = (chain, source) {
                for (who, s, p) in [("B", sb, pair), ("A", sa, ap)] {
                    let cue = s.side_cue.strength();
                    if cue < 1.0 {
                        confidence = confidence.min(cue);
                        if cue < DOUBTFUL {
                            doubts.push(format!("{who}'s sides come from {}", s.side_cue.describe()));
                        }
                    }
                    let margin = s.side_margins.get(p).copied().unwrap_or(0.0);
                    confidence = confidence.min(margin.max(0.0).sqrt());
                    if margin.sqrt() < DOUBTFUL {
                        doubts.push(format!(
                            "{who}'s pair {p} sits more front-to-back than side by side (lateral share {margin:.2})"
                        ));
                    }
                }
                if sa.limb_pairs.len() != sb.limb_pairs.len() {
                    confidence = confidence.min(0.7);
                    doubts.push(format!(
                        "B has {} limb pairs, A {}: pairs matched by attachment order",
                        sb.limb_pairs.len(),
                        sa.limb_pairs.len()
                    ));
                }
            }
            if source.is_some() && !on_chain.is_empty() {
                confidence *= 0.5 + 0.5 * similarity;
                if similarity < 0.5 {
                    doubts.push(format!("its markers move unlike A's (similarity {similarity:.2})"));
                }
            }
            if manual.is_some() {
                confidence = 1.0;
                doubts.clear();
            }
            if source.is_none() {
                confidence = if manual.is_some() { 1.0 } else { 0.0 };
                if manual.is_none() {
                    doubts.push("A has no chain for it: it is not matched".into());
                }
            }
            PartPairing {
                target: chain.id(),
                target_joints: span(b, &joints),
                source: source.map(Chain::id),
                source_joints: source.and_then(|s| {
                    a_chains
                        .iter()
                        .find(|(c, _)| *c == s)
                        .map(|(_, j)| span(a, j))
                }),
                confidence,
                manual: manual.is_some(),
                markers_matched: on_chain.len(),
                doubts,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chain_ids_read_back() {
        for c in [
            Chain::Spine,
            Chain::Limb { pair: 0, side: -1 },
            Chain::Limb { pair: 3, side: 1 },
            Chain::Appendage { index: 2 },
        ] {
            assert_eq!(Chain::parse(&c.id()), Some(c));
        }
        assert_eq!(
            Chain::parse("Limb1.Right"),
            Some(Chain::Limb { pair: 1, side: -1 })
        );
        assert_eq!(Chain::parse("limb1"), None);
        assert_eq!(Chain::parse("tail"), None);
    }
}
