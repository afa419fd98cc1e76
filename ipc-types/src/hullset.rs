//! Packing group hulls into a hull set's slice of [`HullItem`]s and reading them back: per
//! group a header item (id, mode, version, counts), then its vertices, then its triangles.

use crate::wire::{hull_item, HullItem};

/// One group's hull as read off the wire.
#[derive(Clone, Debug, PartialEq)]
pub struct WireGroupHull {
    /// The group id.
    pub group: u32,
    /// 0 relative, 1 absolute.
    pub mode: u32,
    /// The hull's version (increases whenever the group's hull is recomputed).
    pub version: u64,
    /// Vertices in metres.
    pub vertices_m: Vec<[f64; 3]>,
    /// Triangles (indices into `vertices_m`, counter-clockwise seen from outside).
    pub triangles: Vec<[u32; 3]>,
}

/// Why a hull set's payload does not decode.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum HullSetError {
    /// An item is not where the layout says.
    #[error("hull item {index}: expected {expected}, found kind {kind}")]
    Unexpected {
        /// The item's index.
        index: usize,
        /// What was expected.
        expected: &'static str,
        /// The kind found.
        kind: u32,
    },
    /// The payload ends inside a group.
    #[error("the hull set ends inside group {0}")]
    Truncated(u32),
    /// A triangle names a vertex the group does not have.
    #[error("group {group}: a triangle names vertex {index} of {count}")]
    BadIndex {
        /// The group.
        group: u32,
        /// The index.
        index: u32,
        /// The group's vertex count.
        count: u32,
    },
}

/// Appends one group's hull to `items`.
pub fn push_group(items: &mut Vec<HullItem>, g: &WireGroupHull) {
    items.push(HullItem {
        kind: hull_item::GROUP,
        group: g.group,
        a: g.vertices_m.len() as u32,
        b: g.triangles.len() as u32,
        c: g.mode,
        version: g.version,
        ..HullItem::default()
    });
    items.extend(g.vertices_m.iter().map(|&p| HullItem { kind: hull_item::VERTEX, group: g.group, position_m: p, ..HullItem::default() }));
    items.extend(g.triangles.iter().map(|&[a, b, c]| HullItem { kind: hull_item::TRIANGLE, group: g.group, a, b, c, ..HullItem::default() }));
}

/// Reads the groups of a hull set's payload.
pub fn decode(items: &[HullItem]) -> Result<Vec<WireGroupHull>, HullSetError> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < items.len() {
        let h = &items[i];
        if h.kind != hull_item::GROUP {
            return Err(HullSetError::Unexpected { index: i, expected: "a group header", kind: h.kind });
        }
        let (nv, nt) = (h.a as usize, h.b as usize);
        let body = items.get(i + 1..i + 1 + nv + nt).ok_or(HullSetError::Truncated(h.group))?;
        let mut g = WireGroupHull { group: h.group, mode: h.c, version: h.version, vertices_m: Vec::with_capacity(nv), triangles: Vec::with_capacity(nt) };
        for (k, it) in body.iter().enumerate() {
            let (want, name) = if k < nv { (hull_item::VERTEX, "a vertex") } else { (hull_item::TRIANGLE, "a triangle") };
            if it.kind != want {
                return Err(HullSetError::Unexpected { index: i + 1 + k, expected: name, kind: it.kind });
            }
            if k < nv {
                g.vertices_m.push(it.position_m);
            } else {
                for index in [it.a, it.b, it.c] {
                    if index >= h.a {
                        return Err(HullSetError::BadIndex { group: h.group, index, count: h.a });
                    }
                }
                g.triangles.push([it.a, it.b, it.c]);
            }
        }
        out.push(g);
        i += 1 + nv + nt;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra(group: u32, version: u64) -> WireGroupHull {
        WireGroupHull {
            group,
            mode: group % 2,
            version,
            vertices_m: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            triangles: vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]],
        }
    }

    #[test]
    fn groups_round_trip() {
        let groups = vec![tetra(1, 1), tetra(4, 7)];
        let mut items = Vec::new();
        for g in &groups {
            push_group(&mut items, g);
        }
        assert_eq!(items.len(), 2 * 9);
        assert_eq!(decode(&items), Ok(groups));
    }

    #[test]
    fn a_cut_payload_is_an_error() {
        let mut items = Vec::new();
        push_group(&mut items, &tetra(3, 1));
        items.pop();
        assert_eq!(decode(&items), Err(HullSetError::Truncated(3)));
    }

    #[test]
    fn a_bad_index_is_an_error() {
        let mut g = tetra(2, 1);
        g.triangles[1] = [0, 1, 9];
        let mut items = Vec::new();
        push_group(&mut items, &g);
        assert!(matches!(decode(&items), Err(HullSetError::BadIndex { group: 2, index: 9, count: 4 })));
    }
}
