//! JSON rendering of messages (feature `std`): one object per line with a `"type"` key
//! (`"hello"`, `"pose"`, `"status"`) and the message's fields, for scripts.

use crate::message::Message;

/// One JSON object (no trailing newline) for `message`.
pub fn to_json_line(message: &Message) -> String {
    let (kind, value) = match message {
        Message::Hello(h) => ("hello", serde_json::to_value(h)),
        Message::Pose(p) => ("pose", serde_json::to_value(p)),
        Message::Status(s) => ("status", serde_json::to_value(s)),
    };
    let mut map = serde_json::Map::new();
    map.insert("type".to_string(), serde_json::Value::from(kind));
    if let Ok(serde_json::Value::Object(fields)) = value {
        map.extend(fields);
    }
    serde_json::Value::Object(map).to_string()
}
