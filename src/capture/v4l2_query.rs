//! VIDIOC_QUERYCAP and VIDIOC_ENUM_FMT without the `v4l` crate's string handling, which
//! panics (`str::from_utf8(..).unwrap()`) on a driver, card or format name that is not UTF-8;
//! a USB camera's card name is its product string, which cheap cameras fill with Latin-1.
//! Names are decoded lossily here instead.

use v4l::v4l_sys::{v4l2_capability, v4l2_fmtdesc};
use v4l::{Device, FourCC};

/// What VIDIOC_QUERYCAP says about a device.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Capabilities {
    /// Driver name.
    pub driver: String,
    /// Card (device) name.
    pub card: String,
    /// Bus.
    pub bus: String,
    /// The node's capability flags (`device_caps` when the driver reports them, else the
    /// device's `capabilities`).
    pub flags: u32,
}

/// A NUL-padded C string field, decoded lossily.
fn text(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

/// V4L2_CAP_DEVICE_CAPS: `device_caps` holds this node's capabilities.
const CAP_DEVICE_CAPS: u32 = 0x8000_0000;

/// VIDIOC_QUERYCAP on `device`.
pub fn query_caps(device: &Device) -> std::io::Result<Capabilities> {
    // SAFETY: v4l2_capability is a plain C struct (integers and byte arrays) for which all
    // zero bytes are a valid value.
    let mut caps: v4l2_capability = unsafe { std::mem::zeroed() };
    // SAFETY: VIDIOC_QUERYCAP writes one v4l2_capability through the pointer, which points to
    // a live, properly sized and aligned one; the fd stays open while `device` is borrowed.
    unsafe {
        v4l::v4l2::ioctl(
            device.handle().fd(),
            v4l::v4l2::vidioc::VIDIOC_QUERYCAP,
            &mut caps as *mut _ as *mut std::os::raw::c_void,
        )?;
    }
    let flags = if caps.capabilities & CAP_DEVICE_CAPS != 0 {
        caps.device_caps
    } else {
        caps.capabilities
    };
    Ok(Capabilities {
        driver: text(&caps.driver),
        card: text(&caps.card),
        bus: text(&caps.bus_info),
        flags,
    })
}

/// The capture formats of `device` (VIDIOC_ENUM_FMT for video capture): FourCC and the
/// driver's description.
pub fn capture_formats(device: &Device) -> std::io::Result<Vec<(FourCC, String)>> {
    let mut out = Vec::new();
    for index in 0..256u32 {
        // SAFETY: v4l2_fmtdesc is a plain C struct for which all zero bytes are valid.
        let mut desc: v4l2_fmtdesc = unsafe { std::mem::zeroed() };
        desc.index = index;
        desc.type_ = v4l::buffer::Type::VideoCapture as u32;
        // SAFETY: VIDIOC_ENUM_FMT reads the index and type and writes one v4l2_fmtdesc
        // through the pointer, which points to a live, properly sized and aligned one.
        let result = unsafe {
            v4l::v4l2::ioctl(
                device.handle().fd(),
                v4l::v4l2::vidioc::VIDIOC_ENUM_FMT,
                &mut desc as *mut _ as *mut std::os::raw::c_void,
            )
        };
        match result {
            Ok(()) => out.push((FourCC::from(desc.pixelformat), text(&desc.description))),
            // EINVAL past the last format ends the list.
            Err(_) if index > 0 => break,
            Err(e) => return Err(e),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::text;

    #[test]
    fn names_that_are_not_utf8_are_decoded_lossily() {
        assert_eq!(text(b"vivid\0\0\0"), "vivid");
        assert_eq!(text(b"Cam\xe9ra USB\0junk"), "Cam\u{fffd}ra USB");
        assert_eq!(text(b"no terminator"), "no terminator");
    }
}
