//! Identifying the DoF layout: a skeleton id and a hash of the DoF names.

/// Skeleton id of the default 15-joint humanoid (DeepMimic's skeleton).
pub const HUMANOID_SKELETON_ID: u16 = 1;
/// DoF count of the default humanoid: 6 root values + 8 ball joints × 3 + 4 hinges.
pub const HUMANOID_DOF_COUNT: usize = 34;

/// FNV-1a (32-bit) over the DoF names, each followed by one `\n` byte.
pub fn dof_names_hash<'a>(names: impl IntoIterator<Item = &'a str>) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    let mut eat = |b: u8| {
        h ^= b as u32;
        h = h.wrapping_mul(0x0100_0193);
    };
    for name in names {
        for b in name.bytes() {
            eat(b);
        }
        eat(b'\n');
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_reference_values() {
        // FNV-1a of "a\n" and of the empty input.
        assert_eq!(dof_names_hash([]), 0x811c_9dc5);
        assert_eq!(dof_names_hash(["a"]), {
            let mut h: u32 = 0x811c_9dc5;
            for b in [b'a', b'\n'] {
                h = (h ^ b as u32).wrapping_mul(0x0100_0193);
            }
            h
        });
        assert_ne!(dof_names_hash(["ab", "c"]), dof_names_hash(["a", "bc"]));
    }
}
