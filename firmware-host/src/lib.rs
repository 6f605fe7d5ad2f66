//! The rigtrack pose link: the wire protocol between the tracker (host) and downstream
//! controllers (robots, stimulators, exoskeletons, lighting). `#![no_std]` and allocation-free
//! by default so it runs unchanged inside controller firmware; the `std` feature adds host
//! conveniences (JSON rendering, `std::error::Error`) and the `pose-listen` tool.
//!
//! A frame on the wire is `COBS(postcard(Message) ‖ CRC-32C_le) ‖ 0x00`; see `PROTOCOL.md`.
//! Encode with [`encode_frame`]; decode a byte stream with [`Decoder`], which resynchronises
//! on the next `0x00` after any damage and reports what it dropped.

#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod frame;
mod message;
mod names;

#[cfg(feature = "std")]
pub mod json;

pub use frame::{
    encode_frame, max_frame_len, Decoder, EncodeError, FrameError, CRC_ALGORITHM, MAX_FRAME_LEN,
};
pub use message::{
    Hello, Message, PoseRecord, PoseStatus, Status, MAX_CAMERAS, MAX_DOF, PROTOCOL_VERSION,
};
pub use names::{dof_names_hash, HUMANOID_DOF_COUNT, HUMANOID_SKELETON_ID};
