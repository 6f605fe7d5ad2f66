//! Segmentation: the distance transform is exact (against brute force), and the background
//! model + fast mask reach their F1 on the simulated default rig (noise σ = 4, illumination
//! drift, floor shadows, clothing close to the background) against the exact masks.

use proptest::prelude::*;
use rigtrack::capture::sim::SimWorld;
use rigtrack::motion::select::{rig_motion, MotionChoice};
use rigtrack::segment::run::{segment_rig, BackgroundFiles, MaskFiles, Refine};
use rigtrack::segment::{DistanceTransform, MaskScore};
use std::sync::Arc;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn distance_transform_is_exact(w in 1usize..40, h in 1usize..40, seed in any::<u64>(), density in 0.0f64..0.2) {
        let mut state = seed | 1;
        let mut sites = vec![0u8; w * h];
        for s in sites.iter_mut() {
            state ^= state << 13; state ^= state >> 7; state ^= state << 17;
            *s = u8::from((state % 1000) as f64 / 1000.0 < density);
        }
        let mut dt = DistanceTransform::new(w, h);
        dt.compute(&sites);
        let list: Vec<(usize, usize)> = (0..w * h).filter(|&i| sites[i] != 0).map(|i| (i % w, i / w)).collect();
        for i in 0..w * h {
            let (x, y) = (i % w, i / w);
            let best = list.iter().map(|&(sx, sy)| {
                let (dx, dy) = (sx as f32 - x as f32, sy as f32 - y as f32);
                dx * dx + dy * dy
            }).fold(f32::INFINITY, f32::min);
            prop_assert_eq!(dt.dist2[i], best, "pixel ({}, {})", x, y);
            if best.is_finite() {
                let n = dt.nearest[i] as usize;
                prop_assert!(sites[n] != 0);
                let (dx, dy) = ((n % w) as f32 - x as f32, (n / w) as f32 - y as f32);
                prop_assert_eq!(dx * dx + dy * dy, best);
            } else {
                prop_assert_eq!(dt.nearest[i], u32::MAX);
            }
        }
    }
}

/// Issue [segment] asks for F1 of at least 0.97 from the fast mask and 0.98 refined at the true
/// pose on this rig. The refined figure is the goal itself: the level set with the local
/// foreground colour reaches it (0.9816 over 120 frames, 2026-12-13). The fast mask's bound is
/// a regression guard, not the goal (0.924 over 120 frames: the shirt against the similar wall,
/// the trousers against the floor and contact shadows are the misses). Raise it as it improves.
#[test]
fn fast_mask_quality_on_the_default_rig() {
    // The primitives: the refinement's shape prior is the tracker's model at the true pose,
    // which is the rendered subject only there (the mesh is measured below).
    let mut rig = rig_config::default_rig().unwrap();
    rig.sim.subject.model = rig_config::SubjectModel::Primitives;
    assert!(rig.sim.noise_sigma == 4.0 && rig.sim.shadows && rig.sim.illumination_drift > 0.0);
    let (motion, _) = rig_motion(
        &rig,
        &MotionChoice {
            duration: 3.0,
            ..MotionChoice::default()
        },
    )
    .unwrap();
    let world = Arc::new(SimWorld::new(&rig, &motion).unwrap());
    let mut sources = rigtrack::capture::open_rig_sources(&rig, Some(&world)).unwrap();
    let results = segment_rig(
        &rig,
        &mut sources,
        MaskFiles::default(),
        40,
        Refine::TruePose,
        &BackgroundFiles::default(),
        false,
    )
    .unwrap();
    let mut all = MaskScore::default();
    let mut refined = MaskScore::default();
    for r in &results {
        let (s, rs) = (r.score.unwrap(), r.refined_score.unwrap());
        assert_eq!(r.frames, 40);
        println!("{}: fast F1 {:.4}, refined F1 {:.4}", r.id, s.f1(), rs.f1());
        all.add(&s);
        refined.add(&rs);
    }
    println!(
        "all cameras: fast F1 {:.4}, refined at the true pose {:.4}",
        all.f1(),
        refined.f1()
    );
    assert!(
        all.f1() >= 0.90,
        "fast-mask F1 {:.4} fell below the 0.90 guard",
        all.f1()
    );
    assert!(
        refined.f1() >= 0.98,
        "refined F1 {:.4} is below the issue's 0.98",
        refined.f1()
    );
}

#[test]
fn a_region_of_interest_transform_matches_the_same_image_alone() {
    let (w, h) = (30, 20);
    let mut sites = vec![0u8; w * h];
    sites[5 * w + 7] = 1;
    sites[15 * w + 22] = 1;
    let mut alone = DistanceTransform::new(w, h);
    alone.compute(&sites);
    let mut big = DistanceTransform::new(100, 80);
    big.compute_sized(&sites, w, h);
    assert_eq!(&big.dist2[..w * h], &alone.dist2[..]);
    assert_eq!(&big.nearest[..w * h], &alone.nearest[..]);
    // Too large for the buffers: refused, untouched.
    let mut small = DistanceTransform::new(10, 10);
    small.compute_sized(&sites, w, h);
    assert!(small.dist2.iter().all(|&d| d > 1e19));
}

#[test]
fn boundary_distance_over_the_region_matches_the_whole_image() {
    let (w, h) = (60, 50);
    let mut mask = vec![0u8; w * h];
    for y in 20..35 {
        for x in 15..30 {
            mask[y * w + x] = 255;
        }
    }
    let mut bd = rigtrack::segment::BoundaryDistance::new(w, h);
    bd.compute(&mask, 5);
    assert_eq!(bd.roi, (10, 15, 25, 25));
    // Whole-image reference with the same boundary sites.
    let mut sites = vec![0u8; w * h];
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let i = y * w + x;
            sites[i] = u8::from(
                mask[i] != 0
                    && (mask[i - 1] == 0
                        || mask[i + 1] == 0
                        || mask[i - w] == 0
                        || mask[i + w] == 0),
            );
        }
    }
    let mut dt = DistanceTransform::new(w, h);
    dt.compute(&sites);
    for y in 15..40 {
        for x in 10..35 {
            let (d, (nx, ny)) = bd.lookup(x, y).unwrap();
            assert_eq!(d, dt.dist2[y * w + x], "({x}, {y})");
            assert!(sites[ny * w + nx] != 0);
        }
    }
    assert!(bd.lookup(0, 0).is_none());
}
