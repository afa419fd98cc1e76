//! The journal's MCAP layout: topics, schemas, metadata records and version numbers.
//! docs/journal.md describes the same layout for people.

/// Version of the journal layout; a reader refuses other versions.
pub const FORMAT_VERSION: u32 = 1;
/// The MCAP profile name in the header.
pub const PROFILE: &str = "tandem";

/// Edit events: the truth. JSON, one [`crate::EditEvent`] per message, fsync'd.
pub const EDIT_TOPIC: &str = "/tandem/edit";
/// Raw controller frames (buffered), so a session can be replayed from its input.
pub const FRAME_TOPIC: &str = "/tandem/frames";
/// Periodic state snapshots (derived, for fast seeking).
pub const SNAPSHOT_TOPIC: &str = "/tandem/snapshot";

/// Schema name of edit events.
pub const EDIT_SCHEMA_NAME: &str = "tandem.EditEvent";
/// Schema name of snapshots.
pub const SNAPSHOT_SCHEMA_NAME: &str = "tandem.Snapshot";
/// Schema name of controller frames.
pub const FRAME_SCHEMA_NAME: &str = "tandem.ControllerFrame";

/// Name of the metadata record with versions and settings.
pub const META_TANDEM: &str = "tandem";
/// Name of the metadata record holding the resolved scene as canonical JSON (key `json`).
pub const META_SCENE: &str = "tandem.scene";

/// JSON schema (draft 2020-12) of an edit event.
pub const EDIT_SCHEMA: &str = r##"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "tandem.EditEvent",
  "description": "One accepted edit of the Tandem hierarchy, with the state hash after it.",
  "type": "object",
  "additionalProperties": false,
  "required": ["seq", "time_ns", "edit", "state_hash"],
  "properties": {
    "seq": { "type": "integer", "minimum": 1 },
    "time_ns": { "type": "integer", "minimum": 0 },
    "state_hash": { "type": "string", "pattern": "^[0-9a-f]{64}$" },
    "edit": {
      "type": "object",
      "required": ["kind"],
      "properties": {
        "kind": { "enum": ["create_group", "add_object", "nest", "wrap", "delete_group", "set_mode",
                           "set_object_pose", "set_group_pose", "export", "undo", "redo"] },
        "group": { "type": "integer", "minimum": 1 },
        "parent": { "type": "integer", "minimum": 1 },
        "child": { "type": "integer", "minimum": 1 },
        "first": { "type": "integer", "minimum": 1 },
        "second": { "type": "integer", "minimum": 1 },
        "object": { "type": "string" },
        "objects": { "type": "array", "items": { "type": "string" }, "minItems": 1, "maxItems": 2 },
        "mode": { "enum": ["relative", "absolute"] },
        "pose": {
          "type": "object",
          "required": ["translation", "rotation"],
          "properties": {
            "translation": { "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3 },
            "rotation": { "type": "array", "items": { "type": "number" }, "minItems": 4, "maxItems": 4,
                          "description": "unit quaternion [x, y, z, w]" }
          }
        }
      }
    }
  }
}"##;

/// JSON schema of a snapshot.
pub const SNAPSHOT_SCHEMA: &str = r##"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "tandem.Snapshot",
  "description": "The whole hierarchy state after event `seq` (derived; for seeking).",
  "type": "object",
  "required": ["seq", "state_hash", "state"],
  "properties": {
    "seq": { "type": "integer", "minimum": 0 },
    "state_hash": { "type": "string" },
    "state": { "type": "object" }
  }
}"##;

/// A generic JSON schema for controller frames when the frame source supplies none.
pub const GENERIC_FRAME_SCHEMA: &str = r##"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "tandem.ControllerFrame",
  "type": "object"
}"##;

/// Metadata key (in the [`META_TANDEM`] record) of a study's participant label; written only
/// when a session is given one, so unlabelled journals are unchanged (issue 24).
pub const META_STUDY_PARTICIPANT: &str = "study.participant";
/// Metadata key of a study's condition label (e.g. which specification technique was used).
pub const META_STUDY_CONDITION: &str = "study.condition";
/// Metadata key of a study's task label.
pub const META_STUDY_TASK: &str = "study.task";
