//! Posing any rig so that the canonical points its joint map places on it follow canonical
//! positions: how a retargeted motion goes back onto a user's own character.

use mocap_skeleton::joint::LEGS;
use mocap_skeleton::joint::{
    HEAD, HIPS, LEFT_FOOT, LEFT_HAND, LEFT_LEG, NECK, RIGHT_FOOT, RIGHT_HAND, RIGHT_LEG, SPINE,
    SPINE1,
};
use mocap_skeleton::nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use mocap_skeleton::{
    CONTACT_JOINTS, JOINT_COUNT, Motion, Positions, ResolvedMap, Skeleton, SourcePoint,
};

use crate::{IkReport, IkSolver, Target, fitting_ik};

/// Poses a rig, frame by frame, on canonical positions (an answer of the retargeter for a body
/// measured from this rig), keeping the rig's own shape and rest pose wherever they differ.
///
/// Each frame is solved in two passes, both from the rest pose (never from the last frame, so
/// nothing drifts over a long clip):
/// 1. Down the hierarchy, each joint that moves a mapped point turns by the smallest rotation
///    from its rest orientation that puts its points where the answer has them relative to
///    the top of their path (the hips, or the nearest mapped joint above): the shortest arc for
///    one point, the best rotation (Kabsch) for several. So every bone takes the answer's
///    direction from where the rig has put its start. The root moves so that the hips land on
///    the answer's. A chain of several joints for one canonical bone (a five-joint spine, a
///    twist joint on the chain) shares the turn: each joint takes `1/k` of what is left, `k`
///    counting the joints still to go, so the last lands the point.
/// 2. Damped least squares on the legs alone puts the ankles and toes where the answer has
///    them, so that planted feet stay planted.
///
/// The answer comes from a body whose pelvis and shoulders have its source's shape (the angle
/// between the hips' bones, the shoulders' width); a rig's own are rigid and may differ, so
/// its knees, shoulders and hands may stand off the answer's by that difference, while hips,
/// feet and every bone's direction follow it. A rig of the same shape is posed exactly.
///
/// Positions fix each bone's direction, not its roll about itself: the first pass adds no
/// roll, so every bone keeps the roll of its rest pose (a rig whose local axes are rolled
/// differently gets the same world pose). Where the source's orientation is known beyond its
/// positions ([`SegmentTurns`]: the head, the hands, the feet), [`RigPoser::pose_turned`]
/// gives the head joint the source's turn whole and the hands and feet its twist about their
/// bones (after the second pass too, which turns the ankles: a twist about the ankle-to-toe
/// bone leaves the toe where it is). Joints that move no mapped point (fingers, face,
/// twist and prop joints off the chains) keep their rest rotations, as do joints above the
/// hips and joints with fewer than three rotation channels (their axes could not write the
/// answer).
#[derive(Clone, Debug)]
pub struct RigPoser {
    skeleton: Skeleton,
    rest_translations: Vec<Vector3<f64>>,
    rest_rotations: Vec<UnitQuaternion<f64>>,
    /// Per canonical joint: the rig joint carrying it and the offset in its frame.
    points: [(usize, Vector3<f64>); JOINT_COUNT],
    /// Per canonical joint: the joints from the top of its chain (the nearest mapped joint
    /// above, or the hips) down to the joint carrying it.
    paths: [Vec<usize>; JOINT_COUNT],
    /// Per rig joint: the canonical points it turns, with how many turning joints of that
    /// point's chain remain, itself included.
    controls: Vec<Vec<(usize, usize)>>,
    /// Per canonical joint: the canonical joint at the top of its path, whose place on the rig
    /// its target is taken relative to (`None` where the path has no mapped top).
    anchors: [Option<usize>; JOINT_COUNT],
    /// Per rig joint: the canonical joint of [`TURNED_JOINTS`] it is, if any.
    turned: Vec<Option<usize>>,
    /// World rotations of the rest pose.
    rest_world: Vec<UnitQuaternion<f64>>,
    /// Per leg, thigh to knee plus knee to ankle in the rest pose: how far the leg reaches.
    leg_reach: [f64; 2],
    hips: usize,
    /// The rig's up axis (0, 1 or 2).
    up: usize,
    /// Plants the feet: the legs' joints below the hips, the ankles and toes as targets.
    solver: IkSolver,
}

/// Per canonical joint, the world turn (in the rig's world) that the rig joint carrying it
/// should make from its rest orientation, where the source says: see [`TURNED_JOINTS`].
pub type SegmentTurns = [Option<UnitQuaternion<f64>>; JOINT_COUNT];

/// The canonical joints whose orientation a source gives beyond their positions: the head
/// (positions fix none of its turn: its point is the joint), and the hands and feet (positions
/// fix their bone's direction, not its twist).
pub const TURNED_JOINTS: [usize; 5] = [HEAD, LEFT_HAND, RIGHT_HAND, LEFT_FOOT, RIGHT_FOOT];

/// How much of a leg's length the hips are lowered to give it before the second pass: a
/// hair short of straight, where damped least squares converges.
const REACH_SHARE: f64 = 0.999;

/// The knees' weight in the second pass: enough to keep each leg's bend in the answer's
/// plane, too little to pull a foot off its place.
const KNEE_WEIGHT: f64 = 1e-4;

/// The canonical joints of the spine's chain, met exactly where a joint moves several points.
const SPINE_CHAIN: [usize; 4] = [SPINE, SPINE1, NECK, HEAD];

/// The weight of the hips' height against the feet's 1 in the second pass: where the rig's
/// pelvis leaves a straight leg short of its planted foot, the hips sink (as the baseline's
/// do); across, they stay on the answer's.
const SINK_WEIGHT: f64 = 1e-4;

/// Whether a joint's channels can write any rotation.
fn rotates_freely(skeleton: &Skeleton, joint: usize) -> bool {
    skeleton.channels()[joint]
        .iter()
        .filter(|c| c.is_rotation())
        .count()
        == 3
}

impl RigPoser {
    /// A poser for `skeleton` (the rig, in the targets' units) with `map` placed on it and the
    /// rest pose given as local translations and rotations (the rig's first frame, or its
    /// offsets and identity rotations).
    ///
    /// # Panics
    /// When the rest pose has not one entry per joint, or the map is of another skeleton.
    #[track_caller]
    pub fn new(
        skeleton: &Skeleton,
        map: &ResolvedMap,
        rest_translations: &[Vector3<f64>],
        rest_rotations: &[UnitQuaternion<f64>],
    ) -> RigPoser {
        let n = skeleton.len();
        assert!(
            rest_translations.len() == n && rest_rotations.len() == n,
            "the rest pose needs one translation and rotation per joint"
        );
        assert!(
            map.points.iter().all(|p| p.joint < n),
            "the map is of another skeleton"
        );
        let parents = skeleton.parents();
        let points = std::array::from_fn(|i| (map.points[i].joint, map.points[i].offset));
        let hips = map.points[HIPS].joint;
        let above_hips: Vec<usize> = skeleton.ancestors(hips).skip(1).collect();
        // The canonical joint each rig joint is, if any.
        let canonical: Vec<Option<usize>> = (0..n)
            .map(|j| {
                (0..JOINT_COUNT).find(|&i| {
                    map.points[i].joint == j
                        && matches!(map.points[i].source, SourcePoint::Joint(_))
                })
            })
            .collect();
        let mut paths: [Vec<usize>; JOINT_COUNT] = Default::default();
        let mut anchors = [None; JOINT_COUNT];
        let mut controls = vec![Vec::new(); n];
        let mut leg_joints = Vec::new();
        for i in (0..JOINT_COUNT).filter(|&i| i != HIPS) {
            let (carrier, offset) = points[i];
            let is_joint = matches!(map.points[i].source, SourcePoint::Joint(_));
            // The point moves with its carrier's rotation only when it sits off the joint.
            let on_joint = is_joint || offset.norm_squared() < f64::MIN_POSITIVE;
            let mut path = vec![carrier];
            let mut top = if on_joint {
                parents[carrier]
            } else {
                Some(carrier)
            };
            while let Some(j) = top {
                if above_hips.contains(&j) {
                    break;
                }
                if j != carrier {
                    path.push(j);
                }
                if j == hips {
                    anchors[i] = Some(HIPS);
                    break;
                }
                if let Some(c) = canonical[j] {
                    anchors[i] = Some(c);
                    break;
                }
                top = parents[j];
            }
            path.reverse();
            // The joints that turn for this point: the path, less the carrier when the point is
            // the joint itself, less the joints that cannot rotate.
            let turning: Vec<usize> = path
                .iter()
                .copied()
                .filter(|&j| j != carrier || !on_joint)
                .filter(|&j| rotates_freely(skeleton, j))
                .collect();
            for (k, &j) in turning.iter().enumerate() {
                controls[j].push((i, turning.len() - k));
            }
            if CONTACT_JOINTS.contains(&i) || [LEFT_LEG, RIGHT_LEG].contains(&i) {
                leg_joints.extend(turning);
            }
            paths[i] = path;
        }
        let turned = (0..n)
            .map(|j| canonical[j].filter(|c| TURNED_JOINTS.contains(c)))
            .collect();
        let (rest_positions, rest_world) =
            skeleton.forward_kinematics(rest_translations, rest_rotations);
        let rest_point = |i: usize| {
            let (joint, offset): (usize, Vector3<f64>) = points[i];
            rest_positions[joint] + rest_world[joint] * offset
        };
        let leg_reach = LEGS.map(|[up_leg, leg, foot, _]| {
            (rest_point(leg) - rest_point(up_leg)).norm()
                + (rest_point(foot) - rest_point(leg)).norm()
        });
        RigPoser {
            skeleton: skeleton.clone(),
            rest_translations: rest_translations.to_vec(),
            rest_rotations: rest_rotations.to_vec(),
            points,
            paths,
            controls,
            anchors,
            turned,
            rest_world,
            leg_reach,
            hips,
            up: 1,
            solver: IkSolver::new(skeleton, fitting_ik()).with_movable_joints(&leg_joints),
        }
    }

    /// The same poser for a rig whose up axis is `axis` (0 x, 1 y, the default, or 2 z): the
    /// axis along which its hips may sink to plant a foot.
    ///
    /// # Panics
    /// When `axis` is not 0, 1 or 2.
    #[track_caller]
    pub fn with_up_axis(mut self, axis: usize) -> RigPoser {
        assert!(axis < 3, "an axis is 0, 1 or 2");
        self.up = axis;
        self
    }

    /// The rig's skeleton.
    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    /// The first pass alone (see [`RigPoser`]): local translations and rotations.
    pub fn aim(&self, targets: &Positions) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>) {
        self.aim_turned(targets, &[None; JOINT_COUNT])
    }

    /// The first pass with the source's turns of the head, hands and feet.
    pub fn aim_turned(
        &self,
        targets: &Positions,
        turns: &SegmentTurns,
    ) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>) {
        let n = self.skeleton.len();
        let parents = self.skeleton.parents();
        let mut translations = self.rest_translations.clone();
        let mut rotations = self.rest_rotations.clone();
        let mut world_positions = vec![Vector3::zeros(); n];
        let mut world_rotations = vec![UnitQuaternion::identity(); n];
        let mut vectors = Vec::new();
        for j in 0..n {
            let (position, default) = match parents[j] {
                Some(p) => (
                    world_positions[p] + world_rotations[p] * translations[j],
                    world_rotations[p] * rotations[j],
                ),
                None => (translations[0], rotations[0]),
            };
            world_positions[j] = position;
            if j == self.hips {
                // Everything above the hips keeps its rest rotation, so moving the root moves
                // the hips by as much.
                let (_, offset) = self.points[HIPS];
                let shift = targets[HIPS] - (position + default * offset);
                translations[0] += shift;
                for p in &mut world_positions[..=j] {
                    *p += shift;
                }
            }
            let mut world = default;
            if !self.controls[j].is_empty() {
                vectors.clear();
                let mut fewest_left = usize::MAX;
                // The spine's point, where the joint moves one, is met exactly and the others
                // (the hips' legs, the chest's arms) as near as a turn about it allows: a
                // rig's pelvis or shoulders of another shape must not tilt its upper body.
                let primary = self.controls[j]
                    .iter()
                    .position(|&(i, _)| SPINE_CHAIN.contains(&i));
                for &(i, left) in &self.controls[j] {
                    let predicted = self.predict(i, j, world_positions[j], default, &translations);
                    // The target's place relative to the top of its path, where the rig has
                    // put that: the answer's bone directions, on the rig's own shape.
                    let wanted = match self.anchors[i] {
                        Some(a) => world_positions[self.paths[i][0]] + targets[i] - targets[a],
                        None => targets[i],
                    };
                    vectors.push((predicted - world_positions[j], wanted - world_positions[j]));
                    fewest_left = fewest_left.min(left);
                }
                let turn = best_turn(&vectors, primary);
                world = turn.powf(1.0 / fewest_left as f64) * default;
            }
            if let Some(wanted) = self.turned[j].and_then(|c| turns[c]) {
                let wanted = wanted * self.rest_world[j];
                world = match vectors.first() {
                    // Aimed: only the twist about the bone it aimed, which the answer leaves
                    // open.
                    Some((_, bone)) if !self.controls[j].is_empty() => {
                        twist_about(&(wanted * world.inverse()), bone) * world
                    }
                    _ => wanted,
                };
            }
            if world != default {
                rotations[j] = match parents[j] {
                    Some(p) => world_rotations[p].inverse() * world,
                    None => world,
                };
            }
            world_rotations[j] = world;
        }
        (translations, rotations)
    }

    /// Where point `i` would be if `from` (at `position`, turned `rotation` in the world) and
    /// every joint below it on the point's path kept their rest rotations.
    fn predict(
        &self,
        i: usize,
        from: usize,
        position: Vector3<f64>,
        rotation: UnitQuaternion<f64>,
        translations: &[Vector3<f64>],
    ) -> Vector3<f64> {
        let path = &self.paths[i];
        let start = path.iter().position(|&j| j == from).expect("on the path");
        let (mut p, mut r) = (position, rotation);
        for &j in &path[start + 1..] {
            p += r * translations[j];
            r *= self.rest_rotations[j];
        }
        p + r * self.points[i].1
    }

    /// Both passes for one frame: local translations and rotations, and the second pass's
    /// report (over its targets: ankles and toes, the hips across and up, the knees, which it
    /// does not mean to reach; measure the feet with [`RigPoser::mapped_points`]).
    pub fn pose(
        &mut self,
        targets: &Positions,
    ) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>, IkReport) {
        self.pose_turned(targets, &[None; JOINT_COUNT])
    }

    /// Both passes for one frame, the head, hands and feet turned as the source turns them
    /// (see [`SegmentTurns`]).
    pub fn pose_turned(
        &mut self,
        targets: &Positions,
        turns: &SegmentTurns,
    ) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>, IkReport) {
        let (mut translations, mut rotations) = self.aim_turned(targets, turns);
        self.sink_to_reach(&mut translations, &rotations, targets);
        let target = |i: usize, weight: f64| {
            let (joint, offset) = self.points[i];
            Target {
                offset,
                ..Target::joint(joint, targets[i], weight)
            }
        };
        let up = std::array::from_fn::<bool, 3, _>(|axis| axis == self.up);
        let list = [
            target(HIPS, 1.0).on_axes(!up[0], !up[1], !up[2]),
            target(HIPS, SINK_WEIGHT).on_axes(up[0], up[1], up[2]),
            target(CONTACT_JOINTS[0], 1.0),
            target(CONTACT_JOINTS[1], 1.0),
            target(CONTACT_JOINTS[2], 1.0),
            target(CONTACT_JOINTS[3], 1.0),
            // The knees only keep the bend's plane near the answer's.
            target(LEFT_LEG, KNEE_WEIGHT),
            target(RIGHT_LEG, KNEE_WEIGHT),
        ];
        let report = self.solver.solve(&mut translations, &mut rotations, &list);
        self.twist_again(&translations, &mut rotations, turns);
        (translations, rotations, report)
    }

    /// Where the rig's pelvis leaves a leg too short for its ankle's target, lowers the whole
    /// rig along its up axis until both legs reach (to `REACH_SHARE` of their length), before
    /// the second pass: a leg straight at its limit is where damped least squares converges
    /// slowest, and its sink weight alone would need many iterations to bring the hips down.
    fn sink_to_reach(
        &self,
        translations: &mut [Vector3<f64>],
        rotations: &[UnitQuaternion<f64>],
        targets: &Positions,
    ) {
        let points = self.mapped_points(translations, rotations);
        let up = Vector3::ith(self.up, 1.0);
        let mut sink = 0.0_f64;
        for (s, [up_leg, _, foot, _]) in LEGS.iter().enumerate() {
            let reach = self.leg_reach[s] * REACH_SHARE;
            let v = points[*up_leg] - targets[*foot];
            if v.norm() <= reach {
                continue;
            }
            // The smaller d >= 0 with |v - d up| = reach; where no sink reaches, the nearest.
            let along = v.dot(&up);
            let discriminant = along * along - v.norm_squared() + reach * reach;
            let d = if discriminant >= 0.0 {
                along - discriminant.sqrt()
            } else {
                along
            };
            sink = sink.max(d);
        }
        translations[0] -= up * sink;
    }

    /// The second pass turns the ankles to plant the toes, and with them their twist: turn
    /// each aimed joint of [`TURNED_JOINTS`] back to the source's twist about the bone to the
    /// point it aims (which the twist leaves where it is, so the feet stay planted).
    fn twist_again(
        &self,
        translations: &[Vector3<f64>],
        rotations: &mut [UnitQuaternion<f64>],
        turns: &SegmentTurns,
    ) {
        let parents = self.skeleton.parents();
        let (mut positions, mut world) = self.skeleton.forward_kinematics(translations, rotations);
        let mut twisted_joints: Vec<usize> = Vec::new();
        for j in 0..self.skeleton.len() {
            let Some(turn) = self.turned[j].and_then(|c| turns[c]) else {
                continue;
            };
            let Some(&(point, _)) = self.controls[j].first() else {
                continue;
            };
            // The head, hands and feet are on separate chains, so one forward pass serves them
            // all; a rig with one below another is brought up to date.
            if self
                .skeleton
                .ancestors(j)
                .any(|a| twisted_joints.contains(&a))
            {
                (positions, world) = self.skeleton.forward_kinematics(translations, rotations);
            }
            let (carrier, offset) = self.points[point];
            let bone = positions[carrier] + world[carrier] * offset - positions[j];
            let twisted =
                twist_about(&(turn * self.rest_world[j] * world[j].inverse()), &bone) * world[j];
            rotations[j] = match parents[j] {
                Some(p) => world[p].inverse() * twisted,
                None => twisted,
            };
            twisted_joints.push(j);
        }
    }

    /// Every frame of `targets`, as a motion of the rig at `fps`.
    pub fn pose_motion(&mut self, targets: &[Positions], fps: f64) -> (Motion, Vec<IkReport>) {
        self.pose_motion_turned(targets, &[], fps)
    }

    /// Every frame of `targets` with the source's turns of the head, hands and feet, one per
    /// frame (frames past the end of `turns` are posed without).
    pub fn pose_motion_turned(
        &mut self,
        targets: &[Positions],
        turns: &[SegmentTurns],
        fps: f64,
    ) -> (Motion, Vec<IkReport>) {
        let n = self.skeleton.len();
        let mut translations = Vec::with_capacity(targets.len() * n);
        let mut rotations = Vec::with_capacity(targets.len() * n);
        let mut reports = Vec::with_capacity(targets.len());
        for (f, frame) in targets.iter().enumerate() {
            let turn = turns.get(f).copied().unwrap_or([None; JOINT_COUNT]);
            let (t, r, report) = self.pose_turned(frame, &turn);
            translations.extend(t);
            rotations.extend(r);
            reports.push(report);
        }
        let motion = Motion::new(self.skeleton.clone(), fps, translations, rotations);
        (motion, reports)
    }

    /// Canonical positions of the rig's mapped points in one pose (local translations and
    /// rotations).
    pub fn mapped_points(
        &self,
        translations: &[Vector3<f64>],
        rotations: &[UnitQuaternion<f64>],
    ) -> Positions {
        let (positions, world) = self.skeleton.forward_kinematics(translations, rotations);
        self.points
            .map(|(joint, offset)| positions[joint] + world[joint] * offset)
    }
}

/// The part of `rotation` about `axis` (swing-twist decomposition): the turn about the axis
/// that leaves the rest of `rotation` a pure swing. Identity where `rotation` is a half turn
/// about a line across the axis (no twist is defined there).
fn twist_about(rotation: &UnitQuaternion<f64>, axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    let Some(axis) = axis.try_normalize(1e-12) else {
        return UnitQuaternion::identity();
    };
    let q = rotation.quaternion();
    let along = axis * q.imag().dot(&axis);
    let twist = mocap_skeleton::nalgebra::Quaternion::from_parts(q.w, along);
    UnitQuaternion::try_new(twist, 1e-12).unwrap_or_else(UnitQuaternion::identity)
}

/// The rotation that best turns each `from` vector onto its `to` vector: the shortest arc for
/// one (or for vectors along one line), Kabsch's rotation otherwise. With a `primary` vector,
/// the shortest arc for it, then the turn about its new direction that best fits the others.
fn best_turn(
    vectors: &[(Vector3<f64>, Vector3<f64>)],
    primary: Option<usize>,
) -> UnitQuaternion<f64> {
    let usable_vector =
        |(from, to): &(Vector3<f64>, Vector3<f64>)| from.norm() > 1e-9 && to.norm() > 1e-9;
    if let Some((from, to)) = primary.map(|k| vectors[k]).filter(usable_vector) {
        let arc = shortest_arc(&from, &to);
        let axis = to.normalize();
        let (mut cos, mut sin) = (0.0, 0.0);
        for (k, (f, t)) in vectors.iter().enumerate() {
            if Some(k) == primary {
                continue;
            }
            let a = arc * f;
            let (a, b) = (a - axis * axis.dot(&a), t - axis * axis.dot(t));
            cos += a.dot(&b);
            sin += axis.dot(&a.cross(&b));
        }
        let twist = if cos.hypot(sin) > 1e-12 {
            sin.atan2(cos)
        } else {
            0.0
        };
        return UnitQuaternion::from_scaled_axis(axis * twist) * arc;
    }
    let usable: Vec<_> = vectors.iter().filter(|v| usable_vector(v)).collect();
    match usable.as_slice() {
        [] => UnitQuaternion::identity(),
        [(from, to)] => shortest_arc(from, to),
        _ => {
            let covariance: Matrix3<f64> = usable
                .iter()
                .map(|(from, to)| to.normalize() * from.normalize().transpose())
                .sum();
            let svd = covariance.svd(true, true);
            let (u, v_t) = (svd.u.expect("u"), svd.v_t.expect("v_t"));
            let mut singular = svd.singular_values;
            singular.as_mut_slice().sort_by(|a, b| b.total_cmp(a));
            if singular[1] < 1e-6 * singular[0] {
                // All along one line: the turn about it is not decided; take the shortest arc
                // of their sum.
                let from: Vector3<f64> = usable.iter().map(|(f, _)| f.normalize()).sum();
                let to: Vector3<f64> = usable.iter().map(|(_, t)| t.normalize()).sum();
                return shortest_arc(&from, &to);
            }
            let sign = (u * v_t).determinant().signum();
            let rotation = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, sign)) * v_t;
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rotation))
        }
    }
}

/// The shortest arc from one vector's direction to another's.
fn shortest_arc(from: &Vector3<f64>, to: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(from, to).unwrap_or_else(|| {
        // Opposite: half a turn about any axis across the vector.
        let across = from.cross(&Vector3::x());
        let axis = if across.norm() > 1e-6 * from.norm() {
            across
        } else {
            from.cross(&Vector3::y())
        };
        UnitQuaternion::from_scaled_axis(axis.normalize() * std::f64::consts::PI)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn best_turn_finds_the_rotation_of_rigid_vectors() {
        let turn = UnitQuaternion::from_euler_angles(0.3, -1.2, 2.0);
        let from = [
            Vector3::new(9.3, -9.6, 4.8),
            Vector3::new(-9.0, -9.0, 4.0),
            Vector3::new(0.1, 10.0, -0.5),
        ];
        let vectors: Vec<_> = from.iter().map(|v| (*v, turn * v)).collect();
        for primary in [None, Some(0), Some(2)] {
            let found = best_turn(&vectors, primary);
            assert!(found.angle_to(&turn) < 1e-9, "{}", found.angle_to(&turn));
            let two = best_turn(&vectors[..2], primary.filter(|&k| k < 2));
            assert!(two.angle_to(&turn) < 1e-9, "{}", two.angle_to(&turn));
        }
    }

    #[test]
    fn a_primary_vector_is_met_exactly_and_the_others_turn_about_it() {
        // Two legs whose rig spreads them wider than the answer: the spine lands exactly, and
        // the legs come out symmetric about it.
        let spine = (Vector3::new(0.0, 10.0, 0.0), Vector3::new(0.0, 9.0, 4.0));
        let legs = [
            (Vector3::new(9.0, -5.0, 0.0), Vector3::new(6.0, -8.0, -1.0)),
            (
                Vector3::new(-9.0, -5.0, 0.0),
                Vector3::new(-6.0, -8.0, -1.0),
            ),
        ];
        let turn = best_turn(&[legs[0], spine, legs[1]], Some(1));
        assert!(
            (turn * spine.0)
                .normalize()
                .metric_distance(&spine.1.normalize())
                < 1e-12
        );
        let (left, right) = (turn * legs[0].0, turn * legs[1].0);
        assert!((left.x + right.x).abs() < 1e-9, "{left} {right}");
    }
}
