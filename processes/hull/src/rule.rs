//! The one hull rule of a session: which padding its group hulls use, where that padding comes
//! from, how it is recorded in a journal, and the digest every process computes of the hulls it
//! uses for a state (so that tandem-hull, xr and viz can be checked to agree).
//!
//! The padding comes from the scene's `hull_padding_m` (member radius and per-level step
//! alike) unless the session's configuration overrides either value ([`PaddingOverrides`]).
//! The values used are written into the journal's metadata ([`padding_metadata`]); replay
//! reads them back ([`padding_from_metadata`]), so a replay pads exactly as the session did.

use std::collections::BTreeMap;

use tandem_journal::Scene;

use crate::group::{GroupPadding, HullSet};
use crate::quickhull::Hull;

/// Metadata key: the hull rule (the algorithm that produced the group hulls).
pub const META_HULL_RULE: &str = "hull.rule";
/// Metadata key: the member radius in metres.
pub const META_MEMBER_RADIUS_M: &str = "hull.member_radius_m";
/// Metadata key: the per-level step in metres.
pub const META_LEVEL_STEP_M: &str = "hull.level_step_m";
/// Metadata key: the number of directions of the padding polyhedron.
pub const META_SPHERE_DIRECTIONS: &str = "hull.sphere_directions";
/// The value of [`META_HULL_RULE`]: tandem-hull's group hulls (each built in its group's frame
/// from its member layers padded in their own frames, see `group.rs`). v2 padded world-space
/// layers with one world-oriented polyhedron; its journals are refused with the reason.
pub const HULL_RULE: &str = "tandem-hull group v3: exact quickhull in each group's frame, sphere-polyhedron padding per member layer";

/// Overrides of the scene's padding from the session's configuration (`[hull]` in tandem.toml,
/// or the processes' `--member-radius-m` / `--level-step-m` flags). `None` keeps the scene's.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PaddingOverrides {
    /// Radius around member geometry, in metres.
    pub member_radius_m: Option<f64>,
    /// Extra radius per nesting level, in metres.
    pub level_step_m: Option<f64>,
}

/// The padding of `scene`'s group hulls: its `hull_padding_m` for the member radius and the
/// level step, unless `overrides` sets either.
pub fn scene_padding(scene: &Scene, overrides: &PaddingOverrides) -> GroupPadding {
    GroupPadding {
        member_radius_m: overrides.member_radius_m.unwrap_or(scene.hull_padding_m),
        level_step_m: overrides.level_step_m.unwrap_or(scene.hull_padding_m),
        ..GroupPadding::default()
    }
}

/// The journal metadata that records a padding (and the rule it is used with).
pub fn padding_metadata(padding: &GroupPadding) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert(META_HULL_RULE.to_string(), HULL_RULE.to_string());
    // `{:?}` of an f64 prints the shortest text that parses back to the same bits
    m.insert(META_MEMBER_RADIUS_M.to_string(), format!("{:?}", padding.member_radius_m));
    m.insert(META_LEVEL_STEP_M.to_string(), format!("{:?}", padding.level_step_m));
    m.insert(META_SPHERE_DIRECTIONS.to_string(), padding.sphere_directions.to_string());
    m
}

/// Why a journal's recorded hull rule cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RuleError {
    /// The journal names a hull rule this build does not implement.
    #[error("the journal's hulls were made by {recorded:?}; this build implements {HULL_RULE:?} only (replay it with the build that recorded it)")]
    UnknownRule {
        /// The recorded rule.
        recorded: String,
    },
    /// A recorded value does not parse.
    #[error("the journal's {key} is {value:?}, not a number ≥ 0")]
    BadValue {
        /// The metadata key.
        key: &'static str,
        /// Its value.
        value: String,
    },
}

/// The padding a journal's session used: the recorded values, or (a journal from before they
/// were recorded) the scene's padding.
pub fn padding_from_metadata(meta: &BTreeMap<String, String>, scene: &Scene) -> Result<GroupPadding, RuleError> {
    if let Some(rule) = meta.get(META_HULL_RULE) {
        if rule != HULL_RULE {
            return Err(RuleError::UnknownRule { recorded: rule.clone() });
        }
    }
    let number = |key: &'static str| -> Result<Option<f64>, RuleError> {
        match meta.get(key) {
            None => Ok(None),
            Some(v) => match v.parse::<f64>() {
                Ok(x) if x.is_finite() && x >= 0.0 => Ok(Some(x)),
                _ => Err(RuleError::BadValue { key, value: v.clone() }),
            },
        }
    };
    let mut padding = scene_padding(
        scene,
        &PaddingOverrides { member_radius_m: number(META_MEMBER_RADIUS_M)?, level_step_m: number(META_LEVEL_STEP_M)? },
    );
    if let Some(v) = meta.get(META_SPHERE_DIRECTIONS) {
        padding.sphere_directions = v
            .parse::<usize>()
            .map_err(|_| RuleError::BadValue { key: META_SPHERE_DIRECTIONS, value: v.clone() })?;
    }
    Ok(padding)
}

/// A digest of a state's group hulls (BLAKE3): each group's id and the bit patterns of its
/// hull's vertices, sorted. A convex hull is its vertex set, so the digest does not depend on
/// the order vertices or triangles were sent in: tandem-hull's wire sets, xr's and viz's hulls
/// of one state have equal digests exactly when they are the same hulls.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct HullDigest(pub [u8; 32]);

impl HullDigest {
    /// The digest of `(group id, hull vertices in metres)` pairs (any order of groups).
    pub fn of_groups<'a, V>(groups: impl IntoIterator<Item = (u32, V)>) -> HullDigest
    where
        V: IntoIterator<Item = &'a [f64; 3]>,
    {
        let mut sorted: Vec<(u32, Vec<[u64; 3]>)> = groups
            .into_iter()
            .map(|(g, vs)| {
                let mut bits: Vec<[u64; 3]> = vs.into_iter().map(|v| v.map(|c| (c + 0.0).to_bits())).collect();
                bits.sort_unstable();
                (g, bits)
            })
            .collect();
        sorted.sort_unstable();
        let mut h = blake3::Hasher::new();
        h.update(b"tandem hull digest v1");
        h.update(&(sorted.len() as u64).to_le_bytes());
        for (g, bits) in &sorted {
            h.update(&g.to_le_bytes());
            h.update(&(bits.len() as u64).to_le_bytes());
            for v in bits {
                for c in v {
                    h.update(&c.to_le_bytes());
                }
            }
        }
        HullDigest(*h.finalize().as_bytes())
    }

    /// The digest of a hull set (see [`HullDigest::of_groups`]).
    pub fn of_set(set: &HullSet) -> HullDigest {
        Self::of_hulls(set.hulls.iter().map(|(&g, h)| (g, h.hull.as_ref())))
    }

    /// The digest of `(group id, hull)` pairs.
    pub fn of_hulls<'a>(hulls: impl IntoIterator<Item = (u32, &'a Hull)>) -> HullDigest {
        let arrays: Vec<(u32, Vec<[f64; 3]>)> =
            hulls.into_iter().map(|(g, h)| (g, h.vertices.iter().map(|v| v.to_array()).collect())).collect();
        Self::of_groups(arrays.iter().map(|(g, vs)| (*g, vs.iter())))
    }

    /// Lowercase hex.
    pub fn to_hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }
}

impl std::fmt::Display for HullDigest {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.to_hex()[..16])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scene_sets_both_values_unless_overridden_and_metadata_round_trips() {
        let scene = tandem_journal::scene::load_bundled_scene("plates-and-screw").expect("scene");
        let p = scene_padding(&scene, &PaddingOverrides::default());
        assert_eq!((p.member_radius_m, p.level_step_m), (0.008, 0.008));
        let o = scene_padding(&scene, &PaddingOverrides { member_radius_m: None, level_step_m: Some(0.0125) });
        assert_eq!((o.member_radius_m, o.level_step_m), (0.008, 0.0125));
        let meta = padding_metadata(&o);
        assert_eq!(padding_from_metadata(&meta, &scene), Ok(o));
        // a journal from before the values were recorded: the scene's
        assert_eq!(padding_from_metadata(&BTreeMap::new(), &scene), Ok(p));
        let mut other = meta.clone();
        other.insert(META_HULL_RULE.into(), "interim-icosahedron-padded-quickhull-v1".into());
        assert!(matches!(padding_from_metadata(&other, &scene), Err(RuleError::UnknownRule { .. })));
        let mut bad = meta;
        bad.insert(META_LEVEL_STEP_M.into(), "-1".into());
        assert!(matches!(padding_from_metadata(&bad, &scene), Err(RuleError::BadValue { .. })));
    }

    #[test]
    fn the_digest_ignores_order_and_sees_every_bit() {
        let a = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]];
        let b = [[0.0, 0.0, 0.0], [0.0, 1.0, 0.5], [1.0, 0.0, 0.0]];
        let c = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5 + f64::EPSILON]];
        let d = |groups: &[(u32, &[[f64; 3]])]| HullDigest::of_groups(groups.iter().map(|(g, v)| (*g, v.iter())));
        assert_eq!(d(&[(1, &a), (2, &c)]), d(&[(2, &c), (1, &b)]));
        assert_ne!(d(&[(1, &a)]), d(&[(1, &c)]));
        assert_ne!(d(&[(1, &a)]), d(&[(2, &a)]));
        assert_ne!(d(&[(1, &a)]), d(&[]));
    }
}
