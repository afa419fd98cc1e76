//! MuJoCo links and steps a tiny model.
#![allow(clippy::unwrap_used)]

use mujoco_rs::prelude::*;

#[test]
fn mujoco_steps_a_falling_sphere() {
    let xml = r#"<mujoco><worldbody><geom type="plane" size="1 1 0.1"/>
        <body pos="0 0 0.5"><freejoint/><geom type="sphere" size="0.05" mass="1"/></body>
        </worldbody></mujoco>"#;
    let model = MjModel::from_xml_string(xml).unwrap();
    let mut data = MjData::new(&model);
    for _ in 0..2000 {
        data.step();
    }
    let z = data.qpos()[2];
    assert!((z - 0.05).abs() < 2e-3, "sphere rests at z = {z}");
}
