//! The JSON payloads of the assembly spec and the plan topics.

use serde::{Deserialize, Serialize};
use tandem_journal::{Scene, State};

/// Why a payload does not decode.
#[derive(Debug, thiserror::Error)]
pub enum PayloadError {
    /// Not the expected JSON.
    #[error("the {what} payload does not decode: {reason}")]
    Decode {
        /// Which payload.
        what: &'static str,
        /// Why.
        reason: String,
    },
}

/// The assembly spec: the scene and the exported state.
pub fn encode_spec(scene: &Scene, state: &State) -> Result<Vec<u8>, serde_json::Error> {
    serde_json::to_vec(&serde_json::json!({ "scene": scene, "state": state }))
}

/// Reads an assembly spec.
pub fn decode_spec(bytes: &[u8]) -> Result<(Scene, State), PayloadError> {
    let err = |reason: String| PayloadError::Decode { what: "assembly spec", reason };
    #[derive(Deserialize)]
    struct Spec {
        scene: serde_json::Value,
        state: State,
    }
    let spec: Spec = serde_json::from_slice(bytes).map_err(|e| err(e.to_string()))?;
    let scene = Scene::try_from_json(&spec.scene.to_string()).map_err(|e| err(e.to_string()))?;
    let mut state = spec.state;
    state.rebuild_name_index();
    Ok((scene, state))
}

/// A planner's answer: the plan (as the planner serialises it) or why there is none.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanPayload {
    /// The plan as JSON.
    Plan(serde_json::Value),
    /// Planning failed: the reason in plain words.
    Failed(String),
}

/// The settled poses of an assembly spec (sim → planner): authored poses, then gravity and
/// contact, then rest, and the same from the start poses; the planner plans from the settled
/// starts to the settled targets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetsPayload {
    /// Settling ran.
    Settled {
        /// Each object's settled world pose, in scene order.
        poses: Vec<tandem_journal::Pose>,
        /// Each object's settled start pose, in scene order.
        start_poses: Vec<tandem_journal::Pose>,
        /// Each object's distance from its authored position, in millimetres, in scene order.
        displacement_mm: Vec<f64>,
        /// Whether every object came to rest within the settling time.
        rested: bool,
    },
    /// Settling failed: the reason in plain words.
    Failed(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spec_round_trips() {
        let scene = tandem_journal::scene::load_bundled_scene("gear-train").expect("scene");
        let state = State::new(&scene);
        let bytes = encode_spec(&scene, &state).expect("encode");
        let (s2, st2) = decode_spec(&bytes).expect("decode");
        assert_eq!(s2.to_canonical_json().expect("json"), scene.to_canonical_json().expect("json"));
        assert_eq!(st2.hash_hex(), state.hash_hex());
        assert!(decode_spec(b"{}").is_err());
    }
}
