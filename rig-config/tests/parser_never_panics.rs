//! Arbitrary input never panics the rig parser: random bytes, and random edits of a valid rig
//! (which reach much deeper into validation than pure noise does).

use proptest::prelude::*;
use std::path::Path;

const VALID: &str = include_str!("../rigs/sim-4cam.toml");

fn parse(bytes: &[u8]) -> Result<rig_config::Rig, rig_config::RigError> {
    rig_config::parse_rig_bytes(bytes, "fuzz.toml", Path::new("."))
}

/// An edit applied to the valid rig text.
#[derive(Debug, Clone)]
enum Edit {
    Delete(usize, usize),
    Insert(usize, String),
    Replace(usize, u8),
}

fn edit() -> impl Strategy<Value = Edit> {
    let token = prop_oneof![
        Just("=".to_string()),
        Just("[".to_string()),
        Just("]".to_string()),
        Just("\"".to_string()),
        Just("-".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("\n[[camera]]\n".to_string()),
        Just("\n[camera.intrinsics]\n".to_string()),
        Just("1e400".to_string()),
        Just("-9223372036854775808".to_string()),
        "[ -~]{0,8}",
    ];
    prop_oneof![
        (any::<usize>(), 1usize..40).prop_map(|(a, n)| Edit::Delete(a, n)),
        (any::<usize>(), token).prop_map(|(a, s)| Edit::Insert(a, s)),
        (any::<usize>(), any::<u8>()).prop_map(|(a, b)| Edit::Replace(a, b)),
    ]
}

fn apply(text: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut t = text.to_vec();
    for e in edits {
        let len = t.len().max(1);
        match e {
            Edit::Delete(at, n) => {
                let start = at % len;
                let end = (start + n).min(t.len());
                if start < end {
                    t.drain(start..end);
                }
            }
            Edit::Insert(at, s) => {
                let at = (at % len).min(t.len());
                t.splice(at..at, s.bytes());
            }
            Edit::Replace(at, b) => {
                if !t.is_empty() {
                    let at = at % t.len();
                    t[at] = *b;
                }
            }
        }
    }
    t
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        let result = parse(&bytes);
        if let Err(e) = result {
            // Every error renders as lines of file:line:column: path: message.
            for line in e.to_string().lines() {
                prop_assert!(line.starts_with("fuzz.toml:"), "{}", line);
            }
        }
    }

    #[test]
    fn edited_valid_rigs_never_panic(edits in proptest::collection::vec(edit(), 1..6)) {
        let text = apply(VALID.as_bytes(), &edits);
        match parse(&text) {
            Ok(rig) => prop_assert!(rig.cameras.len() >= 2),
            Err(e) => {
                prop_assert!(!e.problems().is_empty());
                for p in e.problems() {
                    prop_assert!(p.line >= 1 && p.column >= 1);
                    prop_assert!(!p.message.is_empty());
                }
            }
        }
    }
}

#[test]
fn invalid_utf8_is_located() {
    let mut bytes = b"[rig]\nname = \"x\"\n".to_vec();
    bytes.extend_from_slice(&[0xff, 0xfe]);
    let err = parse(&bytes).expect_err("not UTF-8");
    let p = &err.problems()[0];
    assert_eq!((p.line, p.column), (3, 1));
    assert!(p.message.contains("UTF-8"));
}

#[test]
fn the_embedded_default_rig_is_valid() {
    let rig = rig_config::default_rig().expect("valid default rig");
    assert_eq!(rig.cameras.len(), 4);
    assert!(rig
        .cameras
        .iter()
        .all(|c| c.width == 640 && c.height == 480 && c.fps == 60.0));
    assert_eq!(rig.volume.size(), glam::DVec3::new(5.0, 2.0, 5.0));
}

#[test]
fn rewriting_sources_keeps_everything_else() {
    let sources: Vec<String> = (0..4).map(|i| format!("replay:cam{i}")).collect();
    let text = rig_config::rewrite_camera_sources(VALID, "sim-4cam.toml", &sources).unwrap();
    let rig = rig_config::parse_rig(&text, "x.toml", Path::new("/rec")).unwrap();
    for (i, cam) in rig.cameras.iter().enumerate() {
        assert_eq!(
            cam.source,
            rig_config::CameraSource::Replay(format!("/rec/cam{i}").into())
        );
    }
    // Only the source values changed: same number of lines, comments intact.
    assert_eq!(text.lines().count(), VALID.lines().count());
    assert!(text.starts_with("# sim-4cam: the embedded default rig."));
}
