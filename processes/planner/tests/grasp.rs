//! The default grasp on thin parts (issue 7): it closes at most 1 cm below a part's top and at
//! half the height of a thinner part, so the fingertips stay above the surface it rests on.

use glam::DVec3;
use tandem_planner::grasp::{default_grasp, DEFAULT_GRASP_DEPTH_M};
use tandem_robot::shape::{Shape, ShapePart};
use tandem_journal::Pose;

fn slab(half_height_m: f64) -> Vec<ShapePart> {
    vec![ShapePart {
        shape: Shape::Box {
            half_extents_m: DVec3::new(0.05, 0.04, half_height_m),
        },
        pose: Pose::IDENTITY,
    }]
}

#[test]
fn default_grasp_depth_is_one_centimetre_or_half_the_height() {
    // (half height, expected TCP height in the object frame)
    for (hh, z) in [
        (0.002, 0.0),                         // 4 mm plate: at its middle
        (0.006, 0.0),                         // 12 mm cover: at its middle
        (0.01, 0.0),                          // 2 cm: exactly 1 cm below the top
        (0.03, 0.03 - DEFAULT_GRASP_DEPTH_M), // 6 cm block: 1 cm below the top
    ] {
        let g = default_grasp(&slab(hh));
        assert!(
            (g.translation.z - z).abs() < 1e-12,
            "half height {hh}: grasp at z = {}",
            g.translation.z
        );
        assert!(g.translation.z <= hh && g.translation.z >= -hh);
        // Tool z points down the object's z.
        let tool_z = g.rotation * DVec3::Z;
        assert!((tool_z - DVec3::NEG_Z).length() < 1e-12);
    }
}
