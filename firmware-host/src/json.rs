//! JSON rendering of messages (feature `std`): one object per line with a `"type"` key
//! (`"hello"`, `"pose"`, `"status"`) and the message's fields, for scripts.

use crate::message::Message;
use serde::Serialize;

/// A message's fields behind its `"type"` key.
#[derive(Serialize)]
struct Tagged<'a, T: Serialize> {
    #[serde(rename = "type")]
    kind: &'static str,
    #[serde(flatten)]
    fields: &'a T,
}

/// Writes one JSON object for `message` (no trailing newline) to `out`. Serialises straight
/// into the writer, so writing into a reused buffer allocates nothing.
pub fn write_json(message: &Message, out: &mut impl std::io::Write) -> serde_json::Result<()> {
    match message {
        Message::Hello(h) => serde_json::to_writer(
            out,
            &Tagged {
                kind: "hello",
                fields: h,
            },
        ),
        Message::Pose(p) => serde_json::to_writer(
            out,
            &Tagged {
                kind: "pose",
                fields: p,
            },
        ),
        Message::Status(s) => serde_json::to_writer(
            out,
            &Tagged {
                kind: "status",
                fields: s,
            },
        ),
    }
}

/// One JSON object (no trailing newline) for `message`.
pub fn to_json_line(message: &Message) -> String {
    let mut out = Vec::with_capacity(256);
    // Writing into a Vec cannot fail, and serde_json writes UTF-8 only.
    let _ = write_json(message, &mut out);
    String::from_utf8(out).unwrap_or_default()
}
