//! The built-in demo dataset: procedural, non-rigid articulated humanoids.
//!
//! A class is a body (bone lengths, widths and thicknesses, drawn once per class); an
//! instance is a pose of that body (joint angles drawn per instance within natural ranges)
//! followed by a random rigid motion. Instances of one class are therefore near-isometric
//! deformations of each other, the invariance the Laplace–Beltrami spectrum has
//! (PAPER.md §1) and what makes the classes separable. Every class `c` with `c % 3 == 2` is
//! a near-twin of class `c − 1`: each of its proportions differs by at most
//! ±`twin_spread` (default [`TWIN_SPREAD`]), so Euclidean kNN confuses the twins and a
//! learned metric is needed.
//!
//! The surface is the zero level set of the smooth union of 14 round cones (tapered
//! capsules) along the bones, meshed by [`super::isosurface`] into a closed genus-0
//! triangle surface. Poses in which body parts that do not share a joint come close (which
//! could add a handle) are rejected and re-drawn from the same random stream. Everything
//! is deterministic: the same `(spec, class, instance)` gives bit-identical meshes on any
//! machine and thread count (ChaCha8 streams, no libm transcendental functions, no
//! parallel reductions).
use super::isosurface;
use super::random::{
    apply, below, chain, mat_mul, random_rotation, rot, signed_unit, stream_seed, unit, X_AXIS,
    Y_AXIS, Z_AXIS,
};
use super::sdf::{ConeUnion, RoundCone};
use crate::mesh::{write_obj, Mesh};
use crate::vec3::{add, scale, V3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Parameters of the demo dataset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DemoSpec {
    /// Number of classes (bodies).
    pub classes: usize,
    /// Instances (poses) per class.
    pub per_class: usize,
    /// Grid cells along the class's rest-pose height (its longest axis): the grid spacing
    /// is that height / resolution, the same for every pose and rotation of the class.
    pub resolution: usize,
    /// Seed of every random draw (bodies, poses, rigid motions, file order).
    pub seed: u64,
    /// Scale of the joint-angle variation in [0, 1]: 0 gives every instance the rest pose
    /// (only the rigid motion differs), 1 the full natural ranges.
    pub pose_noise: f64,
    /// Largest relative difference of a near-twin class's body proportions from its
    /// sibling's, in (0, 1): smaller makes the twins harder to tell apart.
    pub twin_spread: f64,
    /// Which shapes: the articulated humanoids, or cheap bumped spheres ([`super::blob`])
    /// for throughput and memory tests at 10⁴+ meshes (`resolution` unused there).
    pub kind: DemoKind,
}

/// The generator behind a [`DemoSpec`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DemoKind {
    #[default]
    Humanoid,
    Blob,
}

impl Default for DemoSpec {
    /// 6 classes × 10 poses at resolution 44: about 2100–2400 vertices per shape.
    fn default() -> Self {
        DemoSpec {
            classes: 6,
            per_class: 10,
            resolution: 44,
            seed: 2016,
            pose_noise: 1.0,
            twin_spread: TWIN_SPREAD,
            kind: DemoKind::Humanoid,
        }
    }
}

/// Why a [`DemoSpec`] is unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DemoError {
    #[error("demo classes must be at least 1 (got 0)")]
    NoClasses,
    #[error("demo per_class must be at least 1 (got 0)")]
    NoInstances,
    #[error("demo has {0} models, more than the {MAX_MODELS} allowed")]
    TooManyModels(usize),
    #[error("demo resolution {0} is outside {MIN_RESOLUTION}..={MAX_RESOLUTION} grid cells")]
    Resolution(usize),
    #[error("demo pose_noise {0} is outside 0..=1")]
    PoseNoise(f64),
    #[error("demo twin_spread {0} is outside (0, 1)")]
    TwinSpread(f64),
}

/// Most models [`write_demo`] writes (file names have at least four digits).
pub const MAX_MODELS: usize = 1_000_000;
/// Coarsest grid accepted: the thinnest wrist the body prior allows is still about 0.8 cell
/// in radius there, and the rest pose of such bodies meshes (see the tests).
pub const MIN_RESOLUTION: usize = 32;
/// Finest grid accepted (roughly 75k vertices per shape).
pub const MAX_RESOLUTION: usize = 256;
/// Default largest relative difference of a near-twin class's proportions from its sibling's.
pub const TWIN_SPREAD: f64 = 0.04;

impl DemoSpec {
    /// Checks the ranges: at least one class and one instance, at most [`MAX_MODELS`]
    /// models, resolution in [`MIN_RESOLUTION`]..=[`MAX_RESOLUTION`], pose_noise in [0, 1].
    pub fn validate(&self) -> Result<(), DemoError> {
        if self.classes == 0 {
            return Err(DemoError::NoClasses);
        }
        if self.per_class == 0 {
            return Err(DemoError::NoInstances);
        }
        let models = self.models();
        if models > MAX_MODELS {
            return Err(DemoError::TooManyModels(models));
        }
        if !(MIN_RESOLUTION..=MAX_RESOLUTION).contains(&self.resolution) {
            return Err(DemoError::Resolution(self.resolution));
        }
        if !(0.0..=1.0).contains(&self.pose_noise) {
            return Err(DemoError::PoseNoise(self.pose_noise));
        }
        if !(self.twin_spread > 0.0 && self.twin_spread < 1.0) {
            return Err(DemoError::TwinSpread(self.twin_spread));
        }
        Ok(())
    }

    /// Number of models, classes × per_class (saturating).
    pub fn models(&self) -> usize {
        self.classes.saturating_mul(self.per_class)
    }
}

const TAG_BODY: u64 = 0x626f_6479; // "body"
const TAG_POSE: u64 = 0x706f_7365; // "pose"
const TAG_ORDER: u64 = 0x6f72_6472; // "ordr"

// -------------------------------------------------------------------- the body

/// Class identity: lengths and radii in metres (standing height about 1.7–2.0 m).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Body([f64; BODY_PARAMS]);

const THIGH: usize = 0;
const SHIN: usize = 1;
const LOWER_TORSO: usize = 2;
const UPPER_TORSO: usize = 3;
const NECK: usize = 4;
const HEAD: usize = 5;
const UPPER_ARM: usize = 6;
const FOREARM: usize = 7;
const SHOULDER_OUT: usize = 8;
const HIP_OUT: usize = 9;
const CHEST_R: usize = 10;
const WAIST_RATIO: usize = 11;
const ARM_R: usize = 12;
const LEG_R: usize = 13;
const BODY_PARAMS: usize = 14;

/// (mean, relative half-range) of each body parameter, drawn uniformly per class. The
/// limbs are thicker than a real body's so that a ~2000-vertex mesh resolves them.
const BODY_PRIOR: [(f64, f64); BODY_PARAMS] = [
    (0.42, 0.15),  // thigh length
    (0.40, 0.15),  // shin length
    (0.22, 0.15),  // lower torso (pelvis → waist)
    (0.26, 0.15),  // upper torso (waist → chest)
    (0.09, 0.20),  // neck length above the chest sphere
    (0.12, 0.12),  // head radius
    (0.30, 0.15),  // upper-arm length
    (0.28, 0.15),  // forearm length
    (0.07, 0.20),  // shoulder joint beyond the chest radius
    (0.035, 0.25), // hip joint beyond the thigh radius
    (0.16, 0.15),  // chest radius
    (0.85, 0.08),  // waist radius / chest radius
    (0.09, 0.12),  // upper-arm radius at the shoulder
    (0.11, 0.12),  // thigh radius at the hip
];

impl Body {
    fn draw(rng: &mut ChaCha8Rng) -> Body {
        let mut p = [0.0; BODY_PARAMS];
        for (x, &(mean, spread)) in p.iter_mut().zip(BODY_PRIOR.iter()) {
            *x = mean * (1.0 + spread * signed_unit(rng));
        }
        Body(p)
    }

    /// A near-twin: every parameter scaled by a factor in [1 − TWIN_SPREAD, 1 + TWIN_SPREAD).
    fn twin(&self, rng: &mut ChaCha8Rng, spread: f64) -> Body {
        let mut p = self.0;
        for x in &mut p {
            *x *= 1.0 + spread * signed_unit(rng);
        }
        Body(p)
    }

    /// The body of `class` (0-based): drawn from its own stream or, for a near-twin class
    /// (`class % 3 == 2`), the body of `class − 1` perturbed by its own stream.
    fn of_class(seed: u64, class: usize, spread: f64) -> Body {
        let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(seed, TAG_BODY, class as u64, 0));
        if class % 3 == 2 {
            Body::of_class(seed, class - 1, spread).twin(&mut rng, spread)
        } else {
            Body::draw(&mut rng)
        }
    }
}

/// Joint angles of one pose in degrees; see [`POSE_RANGES`].
#[derive(Clone, Copy, Debug, PartialEq)]
struct Pose([f64; POSE_PARAMS]);

const WAIST_FLEX: usize = 0;
const WAIST_SIDE: usize = 1;
const SPINE_TWIST: usize = 2;
const CHEST_FLEX: usize = 3;
const CHEST_SIDE: usize = 4;
const NECK_FLEX: usize = 5;
const NECK_SIDE: usize = 6;
/// Offset of the limb angles of the left (0) and right (1) side.
const SIDE: [usize; 2] = [7, 15];
const SH_ABD: usize = 0;
const SH_FLEX: usize = 1;
const SH_TWIST: usize = 2;
const ELBOW: usize = 3;
const HIP_FLEX: usize = 4;
const HIP_ABD: usize = 5;
const HIP_TWIST: usize = 6;
const KNEE: usize = 7;
const POSE_PARAMS: usize = 23;

/// (rest, min, max) of each joint angle in degrees. Spine: forward flexion and side bend
/// at the waist, twist, flexion and side bend at the chest; neck flexion and side bend;
/// then per side (left, right): shoulder abduction (0 = arm down), shoulder flexion
/// (forward swing), humeral twist, elbow flexion, hip flexion, hip abduction, hip twist,
/// knee flexion. Abductions stay away from 0 so that limbs clear the body.
const POSE_RANGES: [(f64, f64, f64); POSE_PARAMS] = [
    (0.0, -10.0, 25.0),
    (0.0, -12.0, 12.0),
    (0.0, -25.0, 25.0),
    (0.0, -10.0, 20.0),
    (0.0, -10.0, 10.0),
    (0.0, -20.0, 30.0),
    (0.0, -20.0, 20.0),
    // left arm and leg
    (50.0, 25.0, 100.0),
    (0.0, -35.0, 70.0),
    (0.0, -45.0, 45.0),
    (20.0, 0.0, 110.0),
    (0.0, -15.0, 60.0),
    (12.0, 5.0, 35.0),
    (0.0, -25.0, 25.0),
    (10.0, 0.0, 100.0),
    // right arm and leg
    (50.0, 25.0, 100.0),
    (0.0, -35.0, 70.0),
    (0.0, -45.0, 45.0),
    (20.0, 0.0, 110.0),
    (0.0, -15.0, 60.0),
    (12.0, 5.0, 35.0),
    (0.0, -25.0, 25.0),
    (10.0, 0.0, 100.0),
];

impl Pose {
    fn rest() -> Pose {
        Pose(POSE_RANGES.map(|r| r.0))
    }

    /// Each angle = rest + noise·(U − rest), U uniform in [min, max].
    fn draw(rng: &mut ChaCha8Rng, noise: f64) -> Pose {
        let mut p = [0.0; POSE_PARAMS];
        for (x, &(rest, lo, hi)) in p.iter_mut().zip(POSE_RANGES.iter()) {
            let u = lo + (hi - lo) * unit(rng);
            *x = rest + noise * (u - rest);
        }
        Pose(p)
    }
}

// Bones, in the order their round cones are smooth-unioned.
const LOWER_TORSO_BONE: usize = 0;
const UPPER_TORSO_BONE: usize = 1;
const SHOULDER_BAR: usize = 2;
const HIP_BAR: usize = 3;
const NECK_BONE: usize = 4;
const HEAD_BONE: usize = 5;
const L_UPPER_ARM: usize = 6;
const L_FOREARM: usize = 7;
const R_UPPER_ARM: usize = 8;
const R_FOREARM: usize = 9;
const L_THIGH: usize = 10;
const L_SHIN: usize = 11;
const R_THIGH: usize = 12;
const R_SHIN: usize = 13;
const BONES: usize = 14;
/// Upper arm, forearm, thigh, shin of the left (0) and right (1) side.
const LIMB_BONES: [[usize; 4]; 2] = [
    [L_UPPER_ARM, L_FOREARM, L_THIGH, L_SHIN],
    [R_UPPER_ARM, R_FOREARM, R_THIGH, R_SHIN],
];

/// Smooth-union blend radius (metres): rounds the creases at the joints (sharp creases
/// are where a grid cannot resolve the surface). Two solids more than BLEND/2 apart are
/// not bridged: at the midpoint of such a gap both distances are > BLEND/2 and the blend
/// lowers their minimum by at most BLEND/4.
const BLEND: f64 = 0.08;

/// Smallest gap (metres) beyond BLEND/2 between body parts that must stay apart, so that
/// no pose adds a handle and no near-contact depends on the grid.
const CLEARANCE: f64 = 0.05;

/// Bones that meet at a joint (the roots of the thighs and upper arms lie in the pelvis
/// and chest, so those count as joined too).
const JOINTS: [(usize, usize); 17] = [
    (LOWER_TORSO_BONE, UPPER_TORSO_BONE),
    (LOWER_TORSO_BONE, HIP_BAR),
    (LOWER_TORSO_BONE, L_THIGH),
    (LOWER_TORSO_BONE, R_THIGH),
    (UPPER_TORSO_BONE, SHOULDER_BAR),
    (UPPER_TORSO_BONE, NECK_BONE),
    (UPPER_TORSO_BONE, L_UPPER_ARM),
    (UPPER_TORSO_BONE, R_UPPER_ARM),
    (SHOULDER_BAR, L_UPPER_ARM),
    (SHOULDER_BAR, R_UPPER_ARM),
    (HIP_BAR, L_THIGH),
    (HIP_BAR, R_THIGH),
    (NECK_BONE, HEAD_BONE),
    (L_UPPER_ARM, L_FOREARM),
    (R_UPPER_ARM, R_FOREARM),
    (L_THIGH, L_SHIN),
    (R_THIGH, R_SHIN),
];

/// Whether bones `i` and `j` meet at a joint or share a neighbour: such pairs may overlap
/// near that joint (the overlap is one region with the joint, adding no handle).
fn near_in_skeleton(i: usize, j: usize) -> bool {
    let joined = |a: usize, b: usize| JOINTS.contains(&(a.min(b), a.max(b)));
    joined(i, j) || (0..BONES).any(|k| k != i && k != j && joined(i, k) && joined(k, j))
}

/// Pairs near in the skeleton whose far parts must still clear each other:
/// (bone, from t, bone, from t), each bone checked only beyond parameter t (0 at its
/// first end, 1 at its second).
const FAR_ENDS: [(usize, f64, usize, f64); 20] = [
    (L_FOREARM, 0.0, UPPER_TORSO_BONE, 0.0), // hands on the chest
    (R_FOREARM, 0.0, UPPER_TORSO_BONE, 0.0),
    (L_FOREARM, 0.3, SHOULDER_BAR, 0.0), // hands on the shoulders
    (R_FOREARM, 0.3, SHOULDER_BAR, 0.0),
    (L_UPPER_ARM, 0.6, UPPER_TORSO_BONE, 0.0), // elbows on the chest
    (R_UPPER_ARM, 0.6, UPPER_TORSO_BONE, 0.0),
    (L_UPPER_ARM, 0.5, LOWER_TORSO_BONE, 0.0), // elbows on the belly
    (R_UPPER_ARM, 0.5, LOWER_TORSO_BONE, 0.0),
    (L_UPPER_ARM, 0.3, NECK_BONE, 0.0), // upper arms on the neck
    (R_UPPER_ARM, 0.3, NECK_BONE, 0.0),
    (L_UPPER_ARM, 0.5, R_UPPER_ARM, 0.5),  // elbows together
    (L_THIGH, 0.4, R_THIGH, 0.4),          // thighs together below the crotch
    (L_THIGH, 0.5, UPPER_TORSO_BONE, 0.0), // knees on the chest
    (R_THIGH, 0.5, UPPER_TORSO_BONE, 0.0),
    (L_THIGH, 0.7, LOWER_TORSO_BONE, 0.5), // knees on the belly
    (R_THIGH, 0.7, LOWER_TORSO_BONE, 0.5),
    (L_SHIN, 0.0, HIP_BAR, 0.0), // heels on the hips
    (R_SHIN, 0.0, HIP_BAR, 0.0),
    (L_SHIN, 0.3, LOWER_TORSO_BONE, 0.0), // heels on the pelvis
    (R_SHIN, 0.3, LOWER_TORSO_BONE, 0.0),
];

/// The 14 round cones of `body` in `pose`, in the body frame: y up, x the body's left,
/// z forward, the pelvis at the origin. Joint rotations compose from the pelvis outwards;
/// flexion turns −y (a hanging limb) towards +z, abduction towards the body's outside.
fn skeleton(body: &Body, pose: &Pose) -> [RoundCone; BONES] {
    let b = &body.0;
    let a = &pose.0;
    let up = [0.0, 1.0, 0.0];
    let down = [0.0, -1.0, 0.0];
    let chest_r = b[CHEST_R];
    let waist_r = chest_r * b[WAIST_RATIO];
    let pelvis_r = chest_r * 0.95;
    let neck_r = b[HEAD] * 0.45;
    let arm_r = b[ARM_R];
    let leg_r = b[LEG_R];

    // Spine: pelvis → waist → chest → neck → head.
    let r_waist = chain(&[rot(Z_AXIS, a[WAIST_SIDE]), rot(X_AXIS, a[WAIST_FLEX])]);
    let pelvis = [0.0; 3];
    let waist = add(pelvis, scale(apply(&r_waist, up), b[LOWER_TORSO]));
    let r_chest = chain(&[
        r_waist,
        rot(Y_AXIS, a[SPINE_TWIST]),
        rot(Z_AXIS, a[CHEST_SIDE]),
        rot(X_AXIS, a[CHEST_FLEX]),
    ]);
    let chest = add(waist, scale(apply(&r_chest, up), b[UPPER_TORSO]));
    let r_neck = chain(&[
        r_chest,
        rot(Z_AXIS, a[NECK_SIDE]),
        rot(X_AXIS, a[NECK_FLEX]),
    ]);
    let neck_up = apply(&r_neck, up);
    let neck_top = add(chest, scale(neck_up, chest_r + b[NECK]));
    let head_centre = add(neck_top, scale(neck_up, 0.9 * b[HEAD]));
    let head_top = add(head_centre, scale(neck_up, 0.2 * b[HEAD]));
    let chest_left = apply(&r_chest, [1.0, 0.0, 0.0]);
    let shoulders: [V3; 2] =
        [1.0, -1.0].map(|s| add(chest, scale(chest_left, s * (chest_r + b[SHOULDER_OUT]))));
    let hips: [V3; 2] = [1.0, -1.0].map(|s| [s * (leg_r + b[HIP_OUT]), 0.0, 0.0]);

    let mut cones = [RoundCone::new(pelvis, waist, pelvis_r, waist_r); BONES];
    cones[UPPER_TORSO_BONE] = RoundCone::new(waist, chest, waist_r, chest_r);
    cones[SHOULDER_BAR] = RoundCone::new(shoulders[0], shoulders[1], arm_r * 1.05, arm_r * 1.05);
    cones[HIP_BAR] = RoundCone::new(hips[0], hips[1], leg_r, leg_r);
    cones[NECK_BONE] = RoundCone::new(chest, neck_top, neck_r, neck_r);
    cones[HEAD_BONE] = RoundCone::new(head_centre, head_top, b[HEAD], b[HEAD] * 0.95);

    for (side, &s) in [1.0f64, -1.0].iter().enumerate() {
        let q = |k: usize| a[SIDE[side] + k];
        // Arm: swing forward, abduct outwards, twist about the arm (turns the elbow's
        // bending plane); the elbow bends the forearm forward.
        let r_shoulder = chain(&[
            r_chest,
            rot(X_AXIS, -q(SH_FLEX)),
            rot(Z_AXIS, s * q(SH_ABD)),
            rot(Y_AXIS, s * q(SH_TWIST)),
        ]);
        let elbow = add(
            shoulders[side],
            scale(apply(&r_shoulder, down), b[UPPER_ARM]),
        );
        let r_elbow = mat_mul(&r_shoulder, &rot(X_AXIS, -q(ELBOW)));
        let wrist = add(elbow, scale(apply(&r_elbow, down), b[FOREARM]));
        // Leg: flex forward, abduct outwards, twist about the thigh; the knee bends back.
        let r_hip = chain(&[
            rot(X_AXIS, -q(HIP_FLEX)),
            rot(Z_AXIS, s * q(HIP_ABD)),
            rot(Y_AXIS, s * q(HIP_TWIST)),
        ]);
        let knee = add(hips[side], scale(apply(&r_hip, down), b[THIGH]));
        let r_knee = mat_mul(&r_hip, &rot(X_AXIS, q(KNEE)));
        let ankle = add(knee, scale(apply(&r_knee, down), b[SHIN]));

        let [upper_arm, forearm, thigh, shin] = LIMB_BONES[side];
        cones[upper_arm] = RoundCone::new(shoulders[side], elbow, arm_r, arm_r * 0.85);
        cones[forearm] = RoundCone::new(elbow, wrist, arm_r * 0.85, arm_r * 0.75);
        cones[thigh] = RoundCone::new(hips[side], knee, leg_r, leg_r * 0.8);
        cones[shin] = RoundCone::new(knee, ankle, leg_r * 0.8, leg_r * 0.65);
    }
    cones
}

/// Smallest gap between the solids of round cones `a` (beyond parameter `ta`) and `b`
/// (beyond `tb`): min over t of sdf_b(axis_a(t)) − r_a(t), the exact gap of each swept
/// sphere of `a` (a round cone is the union of its swept spheres), at 33 values of t.
fn gap(a: &RoundCone, ta: f64, b: &RoundCone, tb: f64) -> f64 {
    let b = RoundCone::new(b.point_at(tb), b.b, b.radius_at(tb), b.rb);
    (0..=32)
        .map(|i| {
            let t = ta + (1.0 - ta) * f64::from(i) / 32.0;
            b.distance(a.point_at(t)) - a.radius_at(t)
        })
        .fold(f64::INFINITY, f64::min)
}

/// Whether all pairs of bones not near in the skeleton, and the [`FAR_ENDS`] of those that
/// are, are at least BLEND/2 + CLEARANCE apart.
fn clears(cones: &[RoundCone; BONES]) -> bool {
    let need = 0.5 * BLEND + CLEARANCE;
    let apart = (0..BONES)
        .flat_map(|i| (i + 1..BONES).map(move |j| (i, j)))
        .filter(|&(i, j)| !near_in_skeleton(i, j))
        .all(|(i, j)| gap(&cones[i], 0.0, &cones[j], 0.0) >= need);
    apart
        && FAR_ENDS
            .iter()
            .all(|&(i, ti, j, tj)| gap(&cones[i], ti, &cones[j], tj) >= need)
}

/// Rest-pose height of `body` (feet to crown, its longest extent): sets the grid spacing.
fn rest_height(body: &Body) -> f64 {
    let cones = skeleton(body, &Pose::rest());
    let lo = cones
        .iter()
        .map(|c| c.bounds().0[1])
        .fold(f64::INFINITY, f64::min);
    let hi = cones
        .iter()
        .map(|c| c.bounds().1[1])
        .fold(f64::NEG_INFINITY, f64::max);
    hi - lo
}

/// Poses tried before falling back to the rest pose.
const MAX_ATTEMPTS: usize = 256;

/// Generates instance `instance` of class `class` (both 0-based, any value) as a closed,
/// consistently oriented genus-0 triangle mesh with outward normals (0-based indices).
///
/// The body comes from the class's seeded stream; a uniformly random rotation, a
/// translation in [−0.5, 0.5)³ m and the pose from the instance's stream. A pose is
/// re-drawn (from the same stream) while two body parts that must stay apart come closer
/// than BLEND/2 + CLEARANCE, or while the mesh is not a closed genus-0 manifold in one
/// piece; after [`MAX_ATTEMPTS`] tries the rest pose is used. Grid spacing = the class's
/// rest height / `spec.resolution`. Sequential and bit-reproducible. `spec` should pass
/// [`DemoSpec::validate`]; out-of-range resolution and pose_noise are clamped.
pub fn generate_shape(spec: &DemoSpec, class: usize, instance: usize) -> Mesh {
    if spec.kind == DemoKind::Blob {
        return super::blob::blob_shape(spec.seed, class, instance, 0.1 * spec.pose_noise);
    }
    generate(spec, class, instance).0
}

/// Which pose [`generate`] kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Outcome {
    /// The pose drawn at this 0-based attempt.
    Drawn(usize),
    /// Every attempt was rejected: the rest pose.
    Rest,
}

/// [`generate_shape`], also saying which pose was kept.
fn generate(spec: &DemoSpec, class: usize, instance: usize) -> (Mesh, Outcome) {
    let body = Body::of_class(spec.seed, class, spec.twin_spread);
    let resolution = spec.resolution.clamp(MIN_RESOLUTION, MAX_RESOLUTION);
    let noise = if spec.pose_noise.is_nan() {
        0.0
    } else {
        spec.pose_noise.clamp(0.0, 1.0)
    };
    let h = rest_height(&body) / resolution as f64;
    let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(
        spec.seed,
        TAG_POSE,
        class as u64,
        instance as u64,
    ));
    let rotation = random_rotation(&mut rng);
    let shift = [0; 3].map(|_| 0.5 * signed_unit(&mut rng));
    let place = |cones: &[RoundCone; BONES]| ConeUnion {
        cones: cones
            .iter()
            .map(|c| {
                let a = add(apply(&rotation, c.a), shift);
                let b = add(apply(&rotation, c.b), shift);
                RoundCone::new(a, b, c.ra, c.rb)
            })
            .collect(),
        blend: BLEND,
    };
    for attempt in 0..MAX_ATTEMPTS {
        let cones = skeleton(&body, &Pose::draw(&mut rng, noise));
        if !clears(&cones) {
            continue;
        }
        if let Ok(mesh) = isosurface::mesh_zero_set(&place(&cones), h) {
            return (mesh, Outcome::Drawn(attempt));
        }
    }
    let field = place(&skeleton(&body, &Pose::rest()));
    let mesh = match isosurface::mesh_zero_set(&field, h) {
        Ok(mesh) => mesh,
        // Not reached for validated specs (the tests mesh the rest pose of extreme bodies
        // at the coarsest resolution); keep the cleaned extraction rather than nothing.
        Err(_) => isosurface::extract(&field, h).map(|e| e.0).unwrap_or(Mesh {
            vertices: Vec::new(),
            faces: Vec::new(),
        }),
    };
    (mesh, Outcome::Rest)
}

/// The (class, instance) of each model id (0-based, index = model id): all pairs in
/// class-major order, shuffled by a Fisher–Yates permutation from the dataset seed so that
/// the file order does not reveal the class.
pub fn model_assignment(spec: &DemoSpec) -> Result<Vec<(usize, usize)>, DemoError> {
    spec.validate()?;
    let mut pairs: Vec<(usize, usize)> = (0..spec.classes)
        .flat_map(|c| (0..spec.per_class).map(move |i| (c, i)))
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(spec.seed, TAG_ORDER, 0, 0));
    for i in (1..pairs.len()).rev() {
        let j = below(&mut rng, i as u64 + 1) as usize;
        pairs.swap(i, j);
    }
    Ok(pairs)
}

/// What [`write_demo`] produced.
#[derive(Clone, Debug, PartialEq)]
pub struct DemoFiles {
    /// `dir/NNNN.obj` of model id 0, 1, … (file stem = model id, zero-padded).
    pub meshes: Vec<PathBuf>,
    /// `dir/demo.cla`: the class labels in PSB format.
    pub cla: PathBuf,
    /// Class (0-based) of each model id.
    pub labels: Vec<usize>,
    /// How many of these files were (re)written; 0 when all were already up to date.
    pub rewritten: usize,
}

/// Writes the demo dataset into `dir` (created if missing): `NNNN.obj` per model (model id
/// = file stem, 0-based, in [`model_assignment`] order) and `demo.cla` in PSB format:
/// `PSB 1`, `NCLASSES NMODELS`, a blank line, then per class `class_K 0 COUNT` followed by
/// its model ids one per line (ascending, without zero padding), classes separated by a
/// blank line.
///
/// Shapes are generated in parallel with rayon; the bytes do not depend on the thread
/// count. Each file is written atomically (a temporary file in `dir`, then a rename) and
/// only if its content differs, so a repeated call leaves every file untouched. Files of
/// an earlier, larger spec are not removed.
pub fn write_demo(dir: &Path, spec: &DemoSpec) -> std::io::Result<DemoFiles> {
    let pairs = model_assignment(spec)
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e))?;
    std::fs::create_dir_all(dir)?;
    let labels: Vec<usize> = pairs.iter().map(|p| p.0).collect();
    let meshes: Vec<PathBuf> = (0..pairs.len())
        .map(|model| {
            dir.join(format!(
                "{model:0width$}.obj",
                width = name_width(pairs.len())
            ))
        })
        .collect();
    let cla = dir.join("demo.cla");
    let stamp_path = dir.join(STAMP_FILE);
    let stamp = stamp_of(spec);
    // Regenerating is the slow part (an isosurface per shape): skip it when the stamp of
    // the last write names this spec and every file still has the hash recorded then.
    if let Ok(old) = std::fs::read_to_string(&stamp_path) {
        if old == stamp_with_hashes(&stamp, &meshes, &cla).unwrap_or_default() {
            return Ok(DemoFiles {
                meshes,
                cla,
                labels,
                rewritten: 0,
            });
        }
    }
    let written: Vec<(PathBuf, bool)> = pairs
        .par_iter()
        .enumerate()
        .map(|(model, &(class, instance))| {
            let mesh = generate_shape(spec, class, instance);
            let mut bytes = Vec::with_capacity(mesh.vertices.len() * 64 + mesh.faces.len() * 20);
            write_obj(&mesh, &mut bytes)?;
            let path = &meshes[model];
            let changed = write_if_changed(path, &bytes)?;
            Ok((path.clone(), changed))
        })
        .collect::<std::io::Result<_>>()?;
    let cla_changed = write_if_changed(&cla, cla_text(spec.classes, &labels).as_bytes())?;
    let rewritten = written.iter().filter(|w| w.1).count() + usize::from(cla_changed);
    if let Ok(text) = stamp_with_hashes(&stamp, &meshes, &cla) {
        write_if_changed(&stamp_path, text.as_bytes())?;
    }
    Ok(DemoFiles {
        meshes: written.into_iter().map(|w| w.0).collect(),
        cla,
        labels,
        rewritten,
    })
}

/// Digits of the zero-padded file names: 4, or more for 10⁴+ models.
fn name_width(models: usize) -> usize {
    models.saturating_sub(1).max(1).to_string().len().max(4)
}

/// File in the demo folder recording the spec and the file hashes of the last write.
const STAMP_FILE: &str = ".demo-stamp";
/// Bump when the generator's output for a given spec changes.
const GENERATOR_VERSION: u32 = 1;

fn stamp_of(spec: &DemoSpec) -> String {
    format!(
        "csd demo generator v{GENERATOR_VERSION}\n{}\n",
        serde_json::to_string(spec).unwrap_or_default()
    )
}

/// The stamp followed by `blake3 name` of every file; an error if one is unreadable.
fn stamp_with_hashes(stamp: &str, meshes: &[PathBuf], cla: &Path) -> std::io::Result<String> {
    let mut text = stamp.to_string();
    for path in meshes.iter().map(PathBuf::as_path).chain([cla]) {
        let hash = blake3::hash(&std::fs::read(path)?);
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        text.push_str(&format!("{hash} {name}\n"));
    }
    Ok(text)
}

/// PSB `.cla` text for `labels[model id] = class`.
fn cla_text(classes: usize, labels: &[usize]) -> String {
    let mut s = format!("PSB 1\n{} {}\n", classes, labels.len());
    for c in 0..classes {
        let members: Vec<usize> = (0..labels.len()).filter(|&m| labels[m] == c).collect();
        s.push_str(&format!("\nclass_{} 0 {}\n", c, members.len()));
        for m in members {
            s.push_str(&format!("{m}\n"));
        }
    }
    s
}

/// Replaces `path` by `bytes` atomically unless it already holds exactly them; returns
/// whether it wrote.
fn write_if_changed(path: &Path, bytes: &[u8]) -> std::io::Result<bool> {
    if let Ok(old) = std::fs::read(path) {
        if old == bytes {
            return Ok(false);
        }
    }
    crate::atomic_file::write_atomic(path, |f| f.write_all(bytes))?;
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{parse_cla, parse_mesh, MeshFormat};
    use crate::procedural::isosurface::{signed_volume, surface_area, topology, IsoError};
    use crate::vec3::{cross, norm, sub};
    use std::collections::BTreeMap;

    /// Each directed edge is used by exactly one face and its reverse by exactly one
    /// other: closed, every edge shared by two faces, consistently oriented.
    fn assert_closed_and_oriented(m: &Mesh, what: &str) {
        let mut uses: BTreeMap<(u32, u32), usize> = BTreeMap::new();
        for f in &m.faces {
            for r in 0..3 {
                *uses.entry((f[r], f[(r + 1) % 3])).or_insert(0) += 1;
            }
        }
        for (&(a, b), &n) in &uses {
            assert_eq!(n, 1, "{what}: directed edge {a}→{b} used {n} times");
            assert_eq!(uses.get(&(b, a)), Some(&1), "{what}: edge {a}–{b} is open");
        }
    }

    fn bits(m: &Mesh) -> (Vec<[u64; 3]>, Vec<[u32; 3]>) {
        (
            m.vertices.iter().map(|v| v.map(f64::to_bits)).collect(),
            m.faces.clone(),
        )
    }

    /// Lengths at one end of their prior range (twin factor included), radii at the other.
    fn extreme_body(long_and_thin: bool) -> Body {
        let radii = [HEAD, CHEST_R, WAIST_RATIO, ARM_R, LEG_R];
        let mut p = [0.0; BODY_PARAMS];
        for (k, x) in p.iter_mut().enumerate() {
            let (mean, spread) = BODY_PRIOR[k];
            let up = radii.contains(&k) != long_and_thin;
            let sign = if up { 1.0 } else { -1.0 };
            *x = mean * (1.0 + sign * spread) * (1.0 + sign * TWIN_SPREAD);
        }
        Body(p)
    }

    #[test]
    fn default_demo_shapes_are_closed_spheres_and_isometric_within_a_class() {
        let spec = DemoSpec::default();
        let shapes: Vec<(usize, usize, Mesh, Outcome)> = (0..spec.models())
            .into_par_iter()
            .map(|k| {
                let (c, i) = (k / spec.per_class, k % spec.per_class);
                let (m, o) = generate(&spec, c, i);
                (c, i, m, o)
            })
            .collect();
        let mut area = vec![Vec::new(); spec.classes];
        let mut volume = vec![Vec::new(); spec.classes];
        for (c, i, m, outcome) in &shapes {
            let what = format!("class {c} instance {i}");
            assert!(
                matches!(outcome, Outcome::Drawn(_)),
                "{what}: fell back to the rest pose"
            );
            assert_closed_and_oriented(m, &what);
            let t = topology(m);
            assert_eq!(t.bad_vertices, 0, "{what}: non-manifold vertices");
            assert_eq!(t.components, 1, "{what}: components");
            assert_eq!(t.euler, 2, "{what}: euler characteristic");
            assert!(
                (1500..=3000).contains(&m.vertices.len()),
                "{what}: {} vertices",
                m.vertices.len()
            );
            let mut sorted = m.vertices.clone();
            sorted.sort_by(|p, q| p.partial_cmp(q).expect("finite coordinates"));
            assert!(
                sorted.windows(2).all(|w| w[0] != w[1]),
                "{what}: duplicate vertices"
            );
            let h = rest_height(&Body::of_class(spec.seed, *c, spec.twin_spread))
                / spec.resolution as f64;
            let min_area = m
                .faces
                .iter()
                .map(|f| {
                    let [a, b, d] = f.map(|k| m.vertices[k as usize]);
                    0.5 * norm(cross(sub(b, a), sub(d, a)))
                })
                .fold(f64::INFINITY, f64::min);
            assert!(min_area > 1e-3 * h * h, "{what}: face of area {min_area}");
            let v = signed_volume(&m.vertices, &m.faces);
            assert!(v > 0.0, "{what}: volume {v} (normals point inwards)");
            area[*c].push(surface_area(m));
            volume[*c].push(v);
        }
        // Within a class (isometric poses): area and volume equal to a few per cent.
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        let spread = |x: &[f64]| {
            x.iter()
                .map(|a| (a / mean(x) - 1.0).abs())
                .fold(0.0, f64::max)
        };
        let within = (0..spec.classes)
            .map(|c| spread(&area[c]).max(spread(&volume[c])))
            .fold(0.0, f64::max);
        assert!(within < 0.03, "largest within-class deviation {within}");
        // Between classes, near-twins included: area or volume differ by more than that.
        for a in 0..spec.classes {
            for b in a + 1..spec.classes {
                let da = (mean(&area[a]) / mean(&area[b]) - 1.0).abs();
                let dv = (mean(&volume[a]) / mean(&volume[b]) - 1.0).abs();
                assert!(
                    da.max(dv) > within,
                    "classes {a} and {b}: area {da}, volume {dv}"
                );
            }
        }
    }

    #[test]
    fn shapes_are_bit_identical_across_calls_and_thread_counts() {
        let spec = DemoSpec {
            classes: 2,
            per_class: 2,
            resolution: 32,
            ..DemoSpec::default()
        };
        assert_eq!(
            bits(&generate_shape(&spec, 1, 1)),
            bits(&generate_shape(&spec, 1, 1))
        );
        let dirs = [1, 3].map(|threads| {
            let dir = tempfile::tempdir().expect("a temporary directory");
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a thread pool");
            pool.install(|| write_demo(dir.path(), &spec))
                .expect("demo written");
            dir
        });
        for name in ["0000.obj", "0001.obj", "0002.obj", "0003.obj", "demo.cla"] {
            let read = |d: &tempfile::TempDir| std::fs::read(d.path().join(name)).expect("file");
            assert_eq!(
                read(&dirs[0]),
                read(&dirs[1]),
                "{name} differs between thread counts"
            );
        }
    }

    #[test]
    fn write_demo_lists_each_model_once_and_skips_unchanged_files() {
        let spec = DemoSpec {
            classes: 3,
            per_class: 2,
            resolution: 32,
            seed: 7,
            pose_noise: 1.0,
            twin_spread: TWIN_SPREAD,
            kind: DemoKind::Humanoid,
        };
        let dir = tempfile::tempdir().expect("a temporary directory");
        let files = write_demo(dir.path(), &spec).expect("demo written");
        assert_eq!(files.rewritten, 7);
        assert_eq!(files.cla, dir.path().join("demo.cla"));
        for (k, p) in files.meshes.iter().enumerate() {
            assert_eq!(p, &dir.path().join(format!("{k:04}.obj")));
        }
        let text = std::fs::read_to_string(&files.cla).expect("cla");
        assert!(text.starts_with("PSB 1\n3 6\n\nclass_0 0 2\n"), "{text}");
        let cla = parse_cla(&text).expect("a valid cla");
        assert_eq!(cla.class_names, ["class_0", "class_1", "class_2"]);
        let expected: Vec<(u64, usize)> = (0..6).map(|m| (m as u64, files.labels[m])).collect();
        assert_eq!(cla.models, expected);
        for c in 0..3 {
            assert_eq!(files.labels.iter().filter(|&&l| l == c).count(), 2);
        }
        // Each OBJ reads back to exactly the generated mesh.
        let pairs = model_assignment(&spec).expect("valid spec");
        for (m, &(c, i)) in pairs.iter().enumerate() {
            let bytes = std::fs::read(&files.meshes[m]).expect("obj");
            let mesh = parse_mesh(&bytes, MeshFormat::Obj).expect("a valid obj");
            assert_eq!(bits(&mesh), bits(&generate_shape(&spec, c, i)), "model {m}");
        }
        // A repeated build rewrites nothing; a damaged file is restored alone.
        let first = std::fs::read(&files.meshes[0]).expect("obj");
        let again = write_demo(dir.path(), &spec).expect("demo written");
        assert_eq!(
            again,
            DemoFiles {
                rewritten: 0,
                ..files.clone()
            }
        );
        std::fs::write(&files.meshes[0], b"damaged").expect("overwrite");
        assert_eq!(
            write_demo(dir.path(), &spec)
                .expect("demo written")
                .rewritten,
            1
        );
        assert_eq!(std::fs::read(&files.meshes[0]).expect("obj"), first);
        // No temporary files are left behind: 6 meshes, the .cla and the stamp.
        assert_eq!(std::fs::read_dir(dir.path()).expect("listing").count(), 8);
        assert!(dir.path().join(STAMP_FILE).is_file());
    }

    #[test]
    fn model_order_is_a_seeded_permutation_that_hides_the_class() {
        let spec = DemoSpec::default();
        let pairs = model_assignment(&spec).expect("valid spec");
        let mut sorted = pairs.clone();
        sorted.sort_unstable();
        let all: Vec<(usize, usize)> = (0..6).flat_map(|c| (0..10).map(move |i| (c, i))).collect();
        assert_eq!(sorted, all);
        assert_eq!(pairs, model_assignment(&spec).expect("valid spec"));
        assert!(
            pairs.windows(2).any(|w| w[0].0 > w[1].0),
            "file order is sorted by class"
        );
        let other = DemoSpec {
            seed: 1,
            ..DemoSpec::default()
        };
        assert_ne!(pairs, model_assignment(&other).expect("valid spec"));
    }

    #[test]
    fn validate_rejects_each_bad_field() {
        let ok = DemoSpec::default();
        assert_eq!(ok.validate(), Ok(()));
        let bad = |f: fn(&mut DemoSpec)| {
            let mut s = ok.clone();
            f(&mut s);
            s.validate()
        };
        assert_eq!(bad(|s| s.classes = 0), Err(DemoError::NoClasses));
        assert_eq!(bad(|s| s.per_class = 0), Err(DemoError::NoInstances));
        assert_eq!(
            bad(|s| s.per_class = 200_000),
            Err(DemoError::TooManyModels(1_200_000))
        );
        assert_eq!(
            bad(|s| s.twin_spread = 0.0),
            Err(DemoError::TwinSpread(0.0))
        );
        assert_eq!(bad(|s| s.resolution = 31), Err(DemoError::Resolution(31)));
        assert_eq!(bad(|s| s.resolution = 257), Err(DemoError::Resolution(257)));
        assert_eq!(bad(|s| s.pose_noise = 1.5), Err(DemoError::PoseNoise(1.5)));
        assert!(matches!(
            bad(|s| s.pose_noise = f64::NAN),
            Err(DemoError::PoseNoise(_))
        ));
        let dir = tempfile::tempdir().expect("a temporary directory");
        let err = write_demo(
            dir.path(),
            &DemoSpec {
                classes: 0,
                ..ok.clone()
            },
        )
        .expect_err("an invalid spec");
        assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
        assert_eq!(err.to_string(), "demo classes must be at least 1 (got 0)");
    }

    #[test]
    fn a_hand_on_the_chest_is_rejected_and_would_add_a_handle() {
        let body = Body::of_class(2016, 0, TWIN_SPREAD);
        assert!(clears(&skeleton(&body, &Pose::rest())));
        let mut pose = Pose::rest();
        pose.0[SIDE[0] + SH_ABD] = 40.0;
        pose.0[SIDE[0] + SH_TWIST] = -90.0; // elbow bends towards the body
        pose.0[SIDE[0] + ELBOW] = 120.0;
        let cones = skeleton(&body, &pose);
        assert!(!clears(&cones));
        let field = ConeUnion {
            cones: cones.to_vec(),
            blend: BLEND,
        };
        let h = rest_height(&body) / DemoSpec::default().resolution as f64;
        assert_eq!(
            isosurface::mesh_zero_set(&field, h),
            Err(IsoError::NotGenusZero(0))
        );
    }

    #[test]
    fn rest_pose_of_extreme_bodies_meshes_at_the_coarsest_resolution() {
        for long_and_thin in [true, false] {
            let body = extreme_body(long_and_thin);
            let field = ConeUnion {
                cones: skeleton(&body, &Pose::rest()).to_vec(),
                blend: BLEND,
            };
            let h = rest_height(&body) / MIN_RESOLUTION as f64;
            if let Err(e) = isosurface::mesh_zero_set(&field, h) {
                panic!("long and thin {long_and_thin}: {e}");
            }
        }
    }

    #[test]
    fn near_twins_differ_by_at_most_the_twin_spread() {
        let rel = |a: &Body, b: &Body| {
            a.0.iter()
                .zip(&b.0)
                .map(|(x, y)| (y / x - 1.0).abs())
                .fold(0.0, f64::max)
        };
        for seed in [1, 7, 2016] {
            for twin in [2, 5, 8] {
                let d = rel(
                    &Body::of_class(seed, twin - 1, TWIN_SPREAD),
                    &Body::of_class(seed, twin, TWIN_SPREAD),
                );
                assert!(
                    d > 0.0 && d <= TWIN_SPREAD * (1.0 + 1e-12),
                    "seed {seed} class {twin}: {d}"
                );
            }
        }
        // Independent classes of the default demo are further apart than twins.
        for (a, b) in [(0, 1), (0, 3), (1, 3), (1, 4), (3, 4)] {
            let d = rel(
                &Body::of_class(2016, a, TWIN_SPREAD),
                &Body::of_class(2016, b, TWIN_SPREAD),
            );
            assert!(d > TWIN_SPREAD, "classes {a} and {b}: {d}");
        }
    }

    #[test]
    fn zero_pose_noise_draws_the_rest_pose() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        assert_eq!(Pose::draw(&mut rng, 0.0), Pose::rest());
        let p = Pose::draw(&mut rng, 1.0);
        for (x, &(_, lo, hi)) in p.0.iter().zip(POSE_RANGES.iter()) {
            assert!((lo..=hi).contains(x));
        }
    }
}
