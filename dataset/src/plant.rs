//! Planting feet: leg IK that holds still the heels and toes a motion has in contact and keeps
//! every foot above the floor, the second half of the augmentation (and of the baseline
//! retargeter).
//!
//! Each foot is planted as a whole: per frame, the motion's foot (heel and toe) is moved
//! horizontally, turned about the vertical through its heel and, while heel and toe both
//! touch, pitched ([`FootShift`]), so that the points that touch the floor on two frames in a
//! row stay where they were. Heel and toe targets are then always a foot apart and keep the
//! motion's heights (and roll) unless pitched; holding the points one by one, horizontally
//! only, had let the IK lift a held foot up to 28 cm in a frame to reconcile two held points
//! a foot's length could not join.
//!
//! A held place the stance leg cannot reach (the leg straight and the motion's foot crept away
//! from it) is reached by lowering the hips, by at most [`PLANT_DROP_CM`] and smoothly; past
//! that, the foot moves at most [`PLANT_CREEP_CM`] a frame. The hips are otherwise where the
//! motion has them, and only the legs bend.

use mocap_ik::{Damping, IkConfig, IkReport, IkSolver, Target};
use mocap_skeleton::nalgebra::{Vector2, Vector3};
use std::ops::Range;

use mocap_skeleton::{
    Body, CONTACT_JOINTS, Motion, Positions, Ratios, SKELETON_INDEX, body_positions, joint,
};

/// A motion on a body of other proportions.
#[derive(Clone, Debug)]
pub struct Augmented {
    /// The target body.
    pub body: Body,
    /// The ratios it was made with.
    pub ratios: Ratios,
    /// The motion of the body's skeleton ([`Body::skeleton`]), 60 fps.
    pub motion: Motion,
    /// Its canonical joint positions per frame (cm).
    pub positions: Vec<Positions>,
    /// The leg IK report of each frame that needed it (frame, report).
    pub leg_reports: Vec<(usize, IkReport)>,
    /// How far the hips were lowered on each frame (cm, 0 where they were not) so that a
    /// straight stance leg could reach its planted foot.
    pub hip_sinks: Vec<f64>,
}

/// How fast (cm a frame, horizontally) a planted foot may move where the leg cannot reach the
/// place it is held at even with the hips lowered (the motion's foot crept away from it, 30 cm
/// in the longest real runs): with [`PLANT_PITCH_CM`] and the turn's creep under the 0.5 cm a
/// frame that counts as a slide.
pub const PLANT_CREEP_CM: f64 = 0.3;

/// How fast (cm a frame, at each end) the horizontal extent of a foot held at heel and toe
/// follows the motion's when it rolls the foot.
pub const PLANT_PITCH_CM: f64 = 0.1;

/// The low-pass (Hz at 60 fps) of the motion's heel-to-toe extent that a foot held at heel
/// and toe follows (at [`PLANT_PITCH_CM`]): a roll, not the wavering of a foot that stands.
/// Following the extent frame by frame had made the following the skating of feet standing
/// still: measured on 18 Bandai clips of standing actions (raise and wave,
/// validation clips never trained on, arms 0.8 / legs 1.3), the network's output skated 1.5
/// cm/s (its feet waver more than capture's), 0.42 with this filter, and on 12 walks 8.8 ->
/// 8.0 cm/s. The baseline's: 2.75 -> 2.80 cm/s on 30 Bandai validation clips, 5.2 -> 4.7 on
/// 13 CMU clips. Lower cutoffs lag real rolls: at 1 to 2 Hz the CMU 21 walk fixture's
/// baseline skated 3.3 to 5.2 cm/s against 2.6; a slack of 0.5 cm instead, 10.9, its long
/// legs then out of reach.
pub const PLANT_PITCH_FOLLOW_HZ: f64 = 4.0;

/// Frames over which a foot held at heel and toe returns to the motion's pitch once one point
/// lifts (most often the heel, the toe held), eased by a smoothstep on how far, in pitch
/// angle, it was held behind the motion's foot. Returning the pitch at 1 cm of heel-to-toe
/// extent a frame instead, which near flat is several centimetres of the heel's height, the
/// heel of a foot held flatter than the motion's (the network's feet roll early, followed
/// at a low cutoff) rose 2 to 4 cm in its first free frame. Measured on clips never trained
/// on (the hour's model, arms 0.8 / legs 1.3; `lift-off` in `eval`, cm/s², output and
/// baseline): 30 Bandai validation clips 4.00 k and 3.01 k -> 3.52 k and 2.76 k, 13 CMU clips
/// 5.11 k and 6.22 k -> 4.58 k and 5.94 k, skating 2.58 and 2.80 -> 2.30 and 2.52 cm/s
/// (Bandai), the distance to the baseline and the jerk no worse. Over 2 frames 3.51 k and
/// 4.73 k (output, Bandai and CMU), 6: 3.83 k and 4.56 k, 8: 4.05 k and 4.57 k.
const PLANT_PITCH_RELEASE_FRAMES: usize = 4;

/// How fast (cm a frame, at the toe) a foot held turned past [`PLANT_YAW_SLACK`] follows the
/// motion's turn.
const PLANT_YAW_CREEP_CM: f64 = 0.05;

/// How far (radians) a planted foot may stay turned off the motion's before it follows its
/// turn: a foot held flat through a turn on the spot would twist the knee.
const PLANT_YAW_SLACK: f64 = 0.2;

/// How far (cm) the hips may be lowered where a planted foot is out of its leg's reach (the
/// stance leg straight and the motion's foot crept away from where it is held), instead of a
/// slide. Over the prepared CMU 21 and Bandai sets (27 bodies) the hips sink on 5.9% and 21%
/// of frames, by 0.37 and 0.50 cm on average there.
pub const PLANT_DROP_CM: f64 = 3.0;

/// Frames over which a lifted foot returns from where it was planted to the motion's own.
pub const CONTACT_BLEND_FRAMES: usize = 10;

/// The IK that plants feet: legs only, 1e-3 cm. Its damping never falls below 0.5 (cm per
/// radian), so that steps stay small and a leg does not swing through a straight knee.
pub fn leg_ik() -> IkConfig {
    IkConfig {
        damping: Damping::Adaptive {
            initial: 1.0,
            min: 0.5,
            max: 1e8,
        },
        max_iterations: 30,
        tolerance: 1e-3,
        move_root: false,
    }
}

/// How one foot is moved off the planted motion in one frame: pitched so that its horizontal
/// extent from heel to toe is `longer` (cm) more than the motion's (the lower of the two keeps
/// its height, the other rises or falls), turned by `yaw` (radians) about the vertical
/// through its heel, and moved by `heel` (cm, the x and z of the heel's move).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct FootShift {
    heel: Vector2<f64>,
    yaw: f64,
    longer: f64,
}

/// The horizontal part (x, z) of a point.
fn flat(p: &Vector3<f64>) -> Vector2<f64> {
    Vector2::new(p.x, p.z)
}

/// `v` turned by `yaw` in the (x, z) plane.
fn turn(v: Vector2<f64>, yaw: f64) -> Vector2<f64> {
    let (s, c) = yaw.sin_cos();
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// The angle of `v` in the (x, z) plane, in the sense of [`turn`].
fn angle(v: Vector2<f64>) -> f64 {
    v.y.atan2(v.x)
}

/// A foot's horizontal direction from heel to toe, its horizontal extent and its length.
fn extent(heel: &Vector3<f64>, toe: &Vector3<f64>) -> (Vector2<f64>, f64, f64) {
    let along = flat(toe) - flat(heel);
    let across = along.norm();
    let direction = if across > 1e-9 {
        along / across
    } else {
        Vector2::new(1.0, 0.0)
    };
    (direction, across, (toe - heel).norm())
}

impl FootShift {
    /// The horizontal extent from heel to toe the shift gives the foot.
    fn across(&self, heel: &Vector3<f64>, toe: &Vector3<f64>) -> f64 {
        let (_, across, length) = extent(heel, toe);
        (across + self.longer).clamp(0.0, length)
    }

    /// Where the shift puts the foot's heel and toe (x, z).
    fn apply(&self, heel: &Vector3<f64>, toe: &Vector3<f64>) -> [Vector2<f64>; 2] {
        let (direction, _, _) = extent(heel, toe);
        let h = flat(heel) + self.heel;
        [h, h + turn(direction * self.across(heel, toe), self.yaw)]
    }

    /// The heights the shift gives heel and toe: the motion's, unless it pitches the foot.
    fn heights(&self, heel: &Vector3<f64>, toe: &Vector3<f64>) -> [f64; 2] {
        if self.longer == 0.0 {
            return [heel.y, toe.y];
        }
        let (_, _, length) = extent(heel, toe);
        let across = self.across(heel, toe);
        let rise = (length * length - across * across).max(0.0).sqrt();
        if heel.y <= toe.y {
            [heel.y, heel.y + rise]
        } else {
            [toe.y + rise, toe.y]
        }
    }

    /// Both shifts added (for blending one into another).
    fn plus(&self, other: &FootShift) -> FootShift {
        FootShift {
            heel: self.heel + other.heel,
            yaw: self.yaw + other.yaw,
            longer: self.longer + other.longer,
        }
    }

    /// The shift a fraction `s` of the way (0 nothing, 1 all of it).
    fn part(&self, s: f64) -> FootShift {
        FootShift {
            heel: self.heel * s,
            yaw: self.yaw * s,
            longer: self.longer * s,
        }
    }

    /// The shift that puts the points `held` (heel, toe) of the foot at `was` (x, z). One point
    /// held: this shift's turn and pitch are kept ([`Foot::held_shifts`] eases the pitch back
    /// to the motion's). Both held: the foot is turned to line up with where they were and
    /// keeps their distance, except that its extent follows `follow_across` (the motion's,
    /// low-passed) by up to [`PLANT_PITCH_CM`] a frame at each end, so that a foot the motion
    /// rolls while both points count as touching is not held pitched for the rest of the
    /// contact.
    fn holding(
        &self,
        heel: &Vector3<f64>,
        toe: &Vector3<f64>,
        held: [bool; 2],
        was: [Vector2<f64>; 2],
        follow_across: f64,
    ) -> FootShift {
        let (direction, across, length) = extent(heel, toe);
        match held {
            [true, false] => FootShift {
                heel: was[0] - flat(heel),
                ..*self
            },
            [false, true] => {
                let foot = direction * self.across(heel, toe);
                FootShift {
                    heel: was[1] - flat(heel) - turn(foot, self.yaw),
                    ..*self
                }
            }
            [true, true] => {
                let wanted = was[1] - was[0];
                let kept = wanted.norm();
                let follow =
                    (follow_across - kept).clamp(-2.0 * PLANT_PITCH_CM, 2.0 * PLANT_PITCH_CM);
                let extent = (kept + follow).clamp(0.0, length);
                let yaw = if across > 1e-3 && kept > 1e-3 {
                    let turned = angle(wanted) - angle(direction);
                    turned.sin().atan2(turned.cos())
                } else {
                    self.yaw
                };
                // The middle of the foot on the middle of where the points were.
                let middle = 0.5 * (was[0] + was[1]);
                FootShift {
                    heel: middle - flat(heel) - 0.5 * turn(direction * extent, yaw),
                    yaw,
                    longer: extent - across,
                }
            }
            [false, false] => *self,
        }
    }
}

/// One foot of the motion to plant, frame by frame: its heel and toe, the hip it hangs from
/// (as the motion has it, before any sink), and when heel and toe touch the floor.
struct Foot {
    heel: Vec<Vector3<f64>>,
    toe: Vec<Vector3<f64>>,
    hip: Vec<Vector3<f64>>,
    /// Thigh plus shin (cm).
    leg: f64,
    touches: Vec<[bool; 2]>,
}

impl Foot {
    /// Foot `side` (0 left, 1 right) of `positions`, with the flags `contacts` gives it.
    fn new(positions: &[Positions], contacts: &[[bool; 4]], side: usize) -> Foot {
        let [hip_joint, knee_joint, heel_joint, toe_joint] = joint::LEGS[side];
        let leg = positions.first().map_or(0.0, |p| {
            (p[knee_joint] - p[hip_joint]).norm() + (p[heel_joint] - p[knee_joint]).norm()
        });
        Foot {
            heel: positions.iter().map(|p| p[heel_joint]).collect(),
            toe: positions.iter().map(|p| p[toe_joint]).collect(),
            hip: positions.iter().map(|p| p[hip_joint]).collect(),
            leg,
            touches: contacts
                .iter()
                .map(|c| [c[2 * side], c[2 * side + 1]])
                .collect(),
        }
    }

    /// How far the leg reaches at frame `t`: 0.999 of its length (a straight knee is where IK
    /// converges slowest), or as far as the motion's own heel, if that is further.
    fn reach(&self, t: usize) -> f64 {
        (0.999 * self.leg).max((self.heel[t] - self.hip[t]).norm())
    }

    /// The horizontal disc (centre, radius) of moves of the heel's place at frame `t` that
    /// the leg reaches with the hips lowered by `drop`.
    fn reach_disc(&self, t: usize, shift: &FootShift, drop: f64) -> (Vector2<f64>, f64) {
        let reach = self.reach(t);
        let heel_at = flat(&self.heel[t]) + shift.heel;
        let rise = shift.heights(&self.heel[t], &self.toe[t])[0] - (self.hip[t].y - drop);
        let radius = (reach * reach - rise * rise).max(0.0).sqrt();
        (flat(&self.hip[t]) - heel_at, radius)
    }

    /// How far the hips must be lowered at frame `t` for the leg to reach the heel where
    /// `shift` puts it.
    fn drop_needed(&self, t: usize, shift: &FootShift) -> f64 {
        let [at, _] = shift.apply(&self.heel[t], &self.toe[t]);
        let height = shift.heights(&self.heel[t], &self.toe[t])[0];
        let across = (at - flat(&self.hip[t])).norm();
        let reach = self.reach(t);
        let below = self.hip[t].y - height;
        (below - (reach * reach - across * across).max(0.0).sqrt()).max(0.0)
    }

    /// The shifts over one run of contact (`run`: frames where heel or toe touches) that hold
    /// each point touching on a frame and on the one before where it was, starting from no
    /// shift. A turn held past [`PLANT_YAW_SLACK`] follows the motion's at
    /// [`PLANT_YAW_CREEP_CM`] a frame at the toe; a foot held at both points follows the
    /// motion's heel-to-toe extent low-passed at `pitch_follow_hz`.
    fn held_shifts(&self, run: Range<usize>, pitch_follow_hz: f64) -> Vec<FootShift> {
        let mut shift = FootShift::default();
        let mut out = Vec::with_capacity(run.len());
        // The extent a foot held at both points follows: the motion's, low-passed.
        let raw: Vec<f64> = run
            .clone()
            .map(|t| extent(&self.heel[t], &self.toe[t]).1)
            .collect();
        let follow = crate::filter::low_pass_signal(&raw, pitch_follow_hz, 60.0);
        // Once one point is held after both were: the first such frame, and how much steeper
        // (radians) the motion's foot was pitched than the held one then.
        let mut release: Option<(usize, f64)> = None;
        for t in run.clone() {
            if t > run.start {
                let (now, before) = (self.touches[t], self.touches[t - 1]);
                let held = [now[0] && before[0], now[1] && before[1]];
                let was = shift.apply(&self.heel[t - 1], &self.toe[t - 1]);
                let (heel, toe) = (&self.heel[t], &self.toe[t]);
                if held[0] != held[1] {
                    let motion_pitch = pitch(heel, toe, 0.0);
                    let (start, behind) = *release
                        .get_or_insert_with(|| (t, motion_pitch - pitch(heel, toe, shift.longer)));
                    let share = (t + 1 - start) as f64 / (PLANT_PITCH_RELEASE_FRAMES + 1) as f64;
                    let angle = motion_pitch - behind * (1.0 - smoothstep(share));
                    shift.longer = longer_for_pitch(heel, toe, angle);
                } else if held[0] && held[1] {
                    release = None;
                }
                shift = shift.holding(heel, toe, held, was, follow[t - run.start]);
            }
            let length = (flat(&self.toe[t]) - flat(&self.heel[t])).norm().max(1.0);
            if shift.yaw.abs() > PLANT_YAW_SLACK {
                let back = (shift.yaw.abs() - PLANT_YAW_SLACK).min(PLANT_YAW_CREEP_CM / length);
                shift.yaw -= back * shift.yaw.signum();
            }
            out.push(shift);
        }
        out
    }

    /// How far to move the held foot on each frame of a run (added to `held`'s moves): a path
    /// that keeps the heel within the leg's reach with the hips lowered by [`PLANT_DROP_CM`],
    /// moving at most [`PLANT_CREEP_CM`] a frame ([`path_through_discs`]), from the move that
    /// centres the run on the motion's own feet.
    fn anchor_path(&self, run: Range<usize>, held: &[FootShift]) -> Vec<Vector2<f64>> {
        let mean = held.iter().map(|s| s.heel).sum::<Vector2<f64>>() / held.len() as f64;
        let discs: Vec<_> = run
            .zip(held)
            .map(|(t, shift)| self.reach_disc(t, shift, PLANT_DROP_CM))
            .collect();
        path_through_discs(&discs, -mean, PLANT_CREEP_CM)
    }
}

/// A path of points, one in each disc (centre, radius), no step longer than `limit`, starting
/// from all points at `start`. Found by alternating exact projections onto those convex sets
/// (a disc per point, a bound per step), after greedy sweeps; where both cannot hold, the
/// discs win and some steps are longer.
fn path_through_discs(
    discs: &[(Vector2<f64>, f64)],
    start: Vector2<f64>,
    limit: f64,
) -> Vec<Vector2<f64>> {
    let n = discs.len();
    let mut path = vec![start; n];
    let into = |a: &mut Vector2<f64>, (centre, radius): (Vector2<f64>, f64)| -> bool {
        let off = *a - centre;
        let distance = off.norm();
        if distance > radius + 1e-9 {
            *a = centre + off * (radius / distance);
            return true;
        }
        false
    };
    // A start that follows the discs greedily, forwards then backwards (each point into its
    // disc, then no further than the limit from the one before): it carries what one point
    // needs along the whole path at once, where the projections below spread it a point per
    // round (a 335-frame run needed 50,000 rounds without).
    let towards = |from: Vector2<f64>, to: Vector2<f64>| {
        let step = to - from;
        let length = step.norm();
        if length > limit {
            from + step * (limit / length)
        } else {
            to
        }
    };
    for _ in 0..4 {
        for k in 0..n {
            into(&mut path[k], discs[k]);
            if k > 0 {
                path[k] = towards(path[k - 1], path[k]);
            }
        }
        for k in (0..n).rev() {
            into(&mut path[k], discs[k]);
            if k + 1 < n {
                path[k] = towards(path[k + 1], path[k]);
            }
        }
    }
    for _ in 0..2000 {
        let mut moved = false;
        for (a, disc) in path.iter_mut().zip(discs) {
            moved |= into(a, *disc);
        }
        // Each step over the limit shrinks from both ends: the exact projection onto that
        // pair's constraint, taken for the even pairs, then the odd.
        for parity in [1, 2] {
            for k in (parity..n).step_by(2) {
                let step = path[k] - path[k - 1];
                let length = step.norm();
                if length > limit + 1e-9 {
                    let half = step * (0.5 * (length - limit) / length);
                    path[k - 1] += half;
                    path[k] -= half;
                    moved = true;
                }
            }
        }
        if !moved {
            break;
        }
    }
    for (a, disc) in path.iter_mut().zip(discs) {
        into(a, *disc);
    }
    path
}

/// The angle (radians) under the horizontal of the line from heel to toe, the motion's foot
/// lengthened horizontally by `longer` (a [`FootShift`]'s pitch; 0 for the motion's own).
fn pitch(heel: &Vector3<f64>, toe: &Vector3<f64>, longer: f64) -> f64 {
    let (_, across, length) = extent(heel, toe);
    if length < 1e-9 {
        return 0.0;
    }
    ((across + longer).clamp(0.0, length) / length).acos()
}

/// The [`FootShift::longer`] that pitches the motion's foot at `angle` ([`pitch`]).
fn longer_for_pitch(heel: &Vector3<f64>, toe: &Vector3<f64>, angle: f64) -> f64 {
    let (_, across, length) = extent(heel, toe);
    length * angle.clamp(0.0, std::f64::consts::FRAC_PI_2).cos() - across
}

/// 0 at 0, 1 at 1 and beyond, with zero slope at both ends.
fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Start and end (exclusive) of each run of `true`.
fn runs(flags: impl Iterator<Item = bool>) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut start = None;
    let mut length = 0;
    for (t, on) in flags.enumerate() {
        match (on, start) {
            (true, None) => start = Some(t),
            (false, Some(s)) => {
                out.push(s..t);
                start = None;
            }
            _ => {}
        }
        length = t + 1;
    }
    if let Some(s) = start {
        out.push(s..length);
    }
    out
}

/// How each foot (left, right) is shifted off `positions` per frame so that contact points stay
/// still, and how far the hips sink: per run of contact, each point touching on frames t and
/// t + 1 held on t + 1 where it was on t ([`Foot::held_shifts`]), the whole moved where the leg
/// reaches it ([`Foot::anchor_path`]); between runs the shift fades out after a run and in
/// before the next over [`CONTACT_BLEND_FRAMES`] (across the whole gap if it is shorter than
/// two blends). The hips sink by what the further foot needs ([`Foot::drop_needed`]),
/// spread over [`CONTACT_BLEND_FRAMES`] each way.
fn plan_feet(positions: &[Positions], contacts: &[[bool; 4]], pitch_follow_hz: f64) -> Plan {
    let n = positions.len();
    let mut out = vec![[FootShift::default(); 2]; n];
    let mut needed = vec![0.0_f64; n];
    for side in 0..2 {
        let foot = Foot::new(positions, contacts, side);
        let runs = runs(foot.touches.iter().map(|c| c[0] || c[1]));
        for run in &runs {
            let held = foot.held_shifts(run.clone(), pitch_follow_hz);
            let path = foot.anchor_path(run.clone(), &held);
            for ((t, shift), moved) in run.clone().zip(held).zip(path) {
                out[t][side] = FootShift {
                    heel: shift.heel + moved,
                    ..shift
                };
            }
        }
        // The gaps between runs, and before the first and after the last.
        let mut edges = vec![0];
        for run in &runs {
            edges.extend([run.start, run.end]);
        }
        edges.push(n);
        for gap in edges.chunks(2) {
            let (from, to) = (gap[0], gap[1]);
            let after = if from > 0 {
                out[from - 1][side]
            } else {
                FootShift::default()
            };
            let before = if to < n {
                out[to][side]
            } else {
                FootShift::default()
            };
            let frames = (to - from) as f64;
            let blend = (CONTACT_BLEND_FRAMES + 1) as f64;
            for t in from..to {
                let (since, until) = ((t + 1 - from) as f64, (to - t) as f64);
                let (fade_out, fade_in) = if frames + 1.0 <= 2.0 * blend {
                    let u = since / (frames + 1.0);
                    (1.0 - u, u)
                } else {
                    (
                        (1.0 - since / blend).max(0.0),
                        (1.0 - until / blend).max(0.0),
                    )
                };
                out[t][side] = after.part(fade_out).plus(&before.part(fade_in));
            }
        }
        for (t, shifts) in out.iter().enumerate() {
            needed[t] = needed[t].max(foot.drop_needed(t, &shifts[side]));
        }
    }
    // Each frame's drop reaches out over CONTACT_BLEND_FRAMES each way, falling linearly, so
    // the hips sink and rise smoothly around it.
    let reach = CONTACT_BLEND_FRAMES as isize;
    let drops = (0..n as isize)
        .map(|t| {
            let window = (t - reach).max(0)..(t + reach + 1).min(n as isize);
            window
                .map(|u| {
                    let fall = 1.0 - (t - u).abs() as f64 / (reach + 1) as f64;
                    needed[u as usize] * fall
                })
                .fold(0.0, f64::max)
                .min(PLANT_DROP_CM)
        })
        .collect();
    Plan { shifts: out, drops }
}

/// How the feet are planted: each foot's shift and how far the hips are lowered, per frame.
struct Plan {
    shifts: Vec<[FootShift; 2]>,
    drops: Vec<f64>,
}

/// The leg IK targets of one frame (`free`: the motion's heel and toe positions, left then
/// right; `drop`: how far the hips are lowered): a shifted foot's heel and toe where the shift
/// puts them, at the motion's heights (pitched if the shift pitches it); where the hips are
/// lowered, both feet; a foot under the floor lifted onto it as a whole. Returns whether
/// anything must move.
fn frame_targets(
    free: &[Vector3<f64>; 4],
    shifts: &[FootShift; 2],
    drop: f64,
    list: &mut Vec<Target>,
) -> bool {
    list.clear();
    let mut moves = drop > 0.0;
    for (foot, shift) in shifts.iter().enumerate() {
        let (heel, toe) = (free[2 * foot], free[2 * foot + 1]);
        // Where the hips are lowered, both feet stay where the motion (and the shift) puts
        // them: the knees bend.
        let heights = shift.heights(&heel, &toe);
        let lift = (-heights[0].min(heights[1])).max(0.0);
        if *shift == FootShift::default() && lift == 0.0 && drop == 0.0 {
            continue;
        }
        moves = true;
        let at = shift.apply(&heel, &toe);
        for (k, (xz, y)) in at.iter().zip(heights).enumerate() {
            let joint = SKELETON_INDEX[CONTACT_JOINTS[2 * foot + k]];
            let goal = Vector3::new(xz.x, y + lift, xz.y);
            list.push(Target::joint(joint, goal, 1.0).on_axes(true, false, true));
            list.push(Target::joint(joint, goal, 1.0).on_axes(false, true, false));
        }
    }
    moves
}

/// Leg IK on a motion of `body`'s skeleton: each heel and toe `contacts` has touching the floor
/// on two frames in a row stays where it was (where the leg cannot reach it there the hips
/// sink, at most [`PLANT_DROP_CM`], and past that it moves at [`PLANT_CREEP_CM`] a frame), the
/// foot otherwise follows the motion, and none goes under the floor. Only the legs bend
/// (UpLeg, Leg, Foot) and the root only sinks; frames that need nothing are left as they are.
/// A foot held at heel and toe follows the motion's roll at [`PLANT_PITCH_FOLLOW_HZ`].
pub fn plant_feet(
    body: Body,
    ratios: &Ratios,
    motion: Motion,
    contacts: &[[bool; 4]],
    ik: IkConfig,
) -> Augmented {
    plant_feet_rolling_at(body, ratios, motion, contacts, ik, PLANT_PITCH_FOLLOW_HZ)
}

/// [`plant_feet`], a foot held at heel and toe following the motion's heel-to-toe extent
/// low-passed at `pitch_follow_hz` (Hz at 60 fps) in place of [`PLANT_PITCH_FOLLOW_HZ`]: lower
/// for a motion whose feet waver more while they stand than capture's do (the network's).
///
/// # Panics
/// When `pitch_follow_hz` is not between 0 and 30 Hz.
pub fn plant_feet_rolling_at(
    body: Body,
    ratios: &Ratios,
    mut motion: Motion,
    contacts: &[[bool; 4]],
    ik: IkConfig,
    pitch_follow_hz: f64,
) -> Augmented {
    let skeleton = motion.skeleton().clone();
    let frames = motion.frame_count();
    let copied = body_positions(&motion);
    let plan = plan_feet(&copied, contacts, pitch_follow_hz);

    // UpLeg, Leg and Foot of each leg: the toe's bone follows its foot.
    let movable: Vec<usize> = joint::LEGS
        .iter()
        .flat_map(|leg| leg[..3].iter().map(|&j| SKELETON_INDEX[j]))
        .collect();
    let mut solver = IkSolver::new(&skeleton, ik).with_movable_joints(&movable);
    let mut leg_reports = Vec::new();
    let mut list = Vec::with_capacity(8);
    for f in 0..frames {
        let free = CONTACT_JOINTS.map(|j| copied[f][j]);
        let drop = plan.drops[f];
        if !frame_targets(&free, &plan.shifts[f], drop, &mut list) {
            continue;
        }
        let mut t = motion.translations(f).to_vec();
        t[0].y -= drop;
        let mut r = motion.rotations(f).to_vec();
        let mut report = solver.solve(&mut t, &mut r, &list);
        // A leg that cannot reach can leave a point under the floor: hold that point's height
        // at the floor instead, and solve again (a few rounds, as one lift can lower another).
        for _ in 0..3 {
            let (after, _) = skeleton.forward_kinematics(&t, &r);
            let mut lowered = false;
            for &j in &CONTACT_JOINTS {
                let joint = SKELETON_INDEX[j];
                if after[joint].y < -1e-6 {
                    list.retain(|t| !(t.joint == joint && t.axes.y > 0.0));
                    let floor = Vector3::new(after[joint].x, 0.0, after[joint].z);
                    list.push(Target::joint(joint, floor, 1.0).on_axes(false, true, false));
                    lowered = true;
                }
            }
            if !lowered {
                break;
            }
            report = solver.solve(&mut t, &mut r, &list);
        }
        motion.rotations_mut(f).copy_from_slice(&r);
        motion.translations_mut(f)[0].y = t[0].y;
        leg_reports.push((f, report));
    }
    let positions = body_positions(&motion);
    Augmented {
        body,
        ratios: *ratios,
        motion,
        positions,
        leg_reports,
        hip_sinks: plan.drops,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(xz: Vector2<f64>, y: f64) -> Vector3<f64> {
        Vector3::new(xz.x, y, xz.y)
    }

    #[test]
    fn a_held_point_stays_where_it_was_when_the_motion_foot_creeps() {
        let shift = FootShift {
            heel: Vector2::new(1.0, -2.0),
            yaw: 0.1,
            longer: 0.0,
        };
        let (heel, toe) = (Vector3::new(3.0, 8.0, 4.0), Vector3::new(5.0, 2.0, 17.0));
        let was = shift.apply(&heel, &toe);
        // The motion's foot on the next frame: turned and moved, as a source's foot creeps.
        let creep = FootShift {
            heel: Vector2::new(0.7, 0.4),
            yaw: -0.05,
            longer: 0.0,
        };
        let [h, t] = creep.apply(&heel, &toe);
        let (heel, toe) = (point(h, 8.0), point(t, 2.0));
        for held in [[true, false], [false, true], [true, true]] {
            let at = shift
                .holding(&heel, &toe, held, was, extent(&heel, &toe).1)
                .apply(&heel, &toe);
            for k in (0..2).filter(|&k| held[k]) {
                assert!(
                    (at[k] - was[k]).norm() < 1e-9,
                    "{held:?} point {k}: {:?} vs {:?}",
                    at[k],
                    was[k]
                );
            }
        }
    }

    #[test]
    fn a_foot_rolled_while_both_points_touch_is_pitched_and_stays_a_foot_long() {
        // Heel 8 cm up, toe on the floor 15 cm ahead; next frame the motion raises the heel
        // 2 cm (rolling onto the toe), which shortens the foot's horizontal extent by 1.3 cm.
        let (heel, toe) = (Vector3::new(0.0, 8.0, 0.0), Vector3::new(0.0, 0.0, 15.0));
        let length = (toe - heel).norm();
        let was = FootShift::default().apply(&heel, &toe);
        let raised_y: f64 = 10.0;
        let across = (length * length - raised_y * raised_y).sqrt();
        let (heel2, toe2) = (Vector3::new(0.0, raised_y, 15.0 - across), toe);
        let shift =
            FootShift::default().holding(&heel2, &toe2, [true, true], was, extent(&heel2, &toe2).1);
        let at = shift.apply(&heel2, &toe2);
        let heights = shift.heights(&heel2, &toe2);
        for k in 0..2 {
            let moved = (at[k] - was[k]).norm();
            assert!(moved <= PLANT_PITCH_CM + 1e-9, "point {k} moved {moved} cm");
        }
        // The toe keeps its height; the heel rises less than the motion's, so that heel and
        // toe stay a foot apart.
        assert!(heights[1].abs() < 1e-12, "{heights:?}");
        assert!(heights[0] > 8.0 && heights[0] < raised_y, "{heights:?}");
        let apart = (point(at[1], heights[1]) - point(at[0], heights[0])).norm();
        assert!((apart - length).abs() < 1e-9, "{apart} vs {length}");
    }

    /// Heel and toe, frame by frame.
    type HeelsAndToes<P> = Vec<[P; 2]>;

    /// A foot of the motion moving as `feet` (heel, toe) and touching as `touches`, under a
    /// hip that stays 90 cm up, its leg 90 cm long (always within reach).
    fn foot_under_a_still_hip(feet: &HeelsAndToes<Vector3<f64>>, touches: Vec<[bool; 2]>) -> Foot {
        Foot {
            heel: feet.iter().map(|f| f[0]).collect(),
            toe: feet.iter().map(|f| f[1]).collect(),
            hip: vec![Vector3::new(3.0, 90.0, 5.0); feet.len()],
            leg: 90.0,
            touches,
        }
    }

    /// A foot in contact at heel and toe for all `heel_up.len()` frames, 20 cm long, its heel
    /// `heel_up[t]` above the floor: the places the planting (following the foot's roll at
    /// `pitch_follow_hz`) holds heel and toe at (x, z), and the motion's feet.
    fn held_places(
        heel_up: &[f64],
        pitch_follow_hz: f64,
    ) -> (HeelsAndToes<Vector2<f64>>, HeelsAndToes<Vector3<f64>>) {
        let frames = heel_up.len();
        let feet: Vec<[Vector3<f64>; 2]> = heel_up
            .iter()
            .enumerate()
            .map(|(t, &up)| {
                let nudge = 0.2 * (t as f64 * 1.7).sin();
                foot(Vector2::new(3.0 + nudge, -4.0), 0.4, 20.0, 0.0, up)
            })
            .collect();
        let motion = foot_under_a_still_hip(&feet, vec![[true, true]; frames]);
        let held = motion
            .held_shifts(0..frames, pitch_follow_hz)
            .iter()
            .zip(&feet)
            .map(|(shift, [heel, toe])| shift.apply(heel, toe))
            .collect();
        (held, feet)
    }

    #[test]
    fn a_flat_foot_held_at_heel_and_toe_stays_still_while_the_motion_foot_wavers() {
        // The motion's heel up 2 cm on every other frame, as a network's foot wavers (the
        // heel-to-toe extent by 0.1 cm): following it frame by frame, each held point would
        // travel 0.05 cm a frame, 10 cm over the 200 frames.
        let heel_up: Vec<f64> = (0..200)
            .map(|t| if t % 2 == 0 { 2.0 } else { 0.0 })
            .collect();
        let (held, _) = held_places(&heel_up, PLANT_PITCH_FOLLOW_HZ);
        for point in 0..2 {
            let travelled = travelled(&held, point);
            assert!(travelled < 0.1, "point {point} travelled {travelled} cm");
        }
    }

    /// How far (cm) point `point` (0 heel, 1 toe) of `held` travels from first frame to last.
    fn travelled(held: &HeelsAndToes<Vector2<f64>>, point: usize) -> f64 {
        held.windows(2)
            .map(|w| (w[1][point] - w[0][point]).norm())
            .sum()
    }

    #[test]
    fn a_lower_roll_cutoff_holds_a_foot_that_pitches_to_and_fro_stiller() {
        // The motion's heel rocks 0 to 4 cm up at 2.5 Hz for 4 s, as the network's standing
        // feet do: at the baseline's cutoff the held points follow part of it, at the 1 Hz
        // of the network's output (mocap's NETWORK_PITCH_FOLLOW_HZ) under a third as far.
        let heel_up: Vec<f64> = (0..240)
            .map(|t| 2.0 - 2.0 * (2.0 * std::f64::consts::PI * 2.5 * t as f64 / 60.0).cos())
            .collect();
        let (baseline, _) = held_places(&heel_up, PLANT_PITCH_FOLLOW_HZ);
        let (lower, _) = held_places(&heel_up, 1.0);
        for point in 0..2 {
            let (at_baseline, at_lower) = (travelled(&baseline, point), travelled(&lower, point));
            assert!(at_baseline > 1.0, "point {point}: {at_baseline} cm");
            assert!(
                at_lower < at_baseline / 3.0,
                "point {point}: {at_lower} cm against {at_baseline}"
            );
        }
    }

    #[test]
    fn a_foot_held_at_heel_and_toe_follows_a_real_roll() {
        // The heel rises smoothly from the floor to 6 cm over half a second, then stays: the
        // held foot's extent ends where the motion's does (19.1 cm), not held flat, at the
        // baseline's cutoff and at the network output's lower one.
        let heel_up: Vec<f64> = (0..90)
            .map(|t| 6.0 * (0.5 - 0.5 * (std::f64::consts::PI * (t.min(30) as f64) / 30.0).cos()))
            .collect();
        for pitch_follow_hz in [PLANT_PITCH_FOLLOW_HZ, 1.0] {
            let (held, feet) = held_places(&heel_up, pitch_follow_hz);
            let last = held.len() - 1;
            let [heel, toe] = feet[last];
            let motion_extent = (flat(&toe) - flat(&heel)).norm();
            let held_extent = (held[last][1] - held[last][0]).norm();
            assert!(
                (held_extent - motion_extent).abs() < 0.05,
                "{pitch_follow_hz} Hz: held {held_extent} cm against the motion's {motion_extent}"
            );
            assert!(motion_extent < 19.2, "{motion_extent}");
        }
    }

    /// A foot (heel, toe) of the given 3D length: heel `heel_up` above the toe's height
    /// `toe_y`, pointing along `direction` (radians) from a heel at `at`.
    fn foot(
        at: Vector2<f64>,
        direction: f64,
        length: f64,
        toe_y: f64,
        heel_up: f64,
    ) -> [Vector3<f64>; 2] {
        let across = (length * length - heel_up * heel_up).sqrt();
        let toe = at + turn(Vector2::new(across, 0.0), direction);
        [point(at, toe_y + heel_up), point(toe, toe_y)]
    }

    proptest::proptest! {
        /// Whatever the motion's foot does from one frame to the next (creeps, turns, rolls),
        /// holding puts a single held point exactly where it was, two held points within
        /// PLANT_PITCH_CM of where they were, and keeps heel and toe a foot apart.
        #[test]
        fn holding_keeps_held_points_and_the_foot_length(
            x in -50.0..50.0f64, z in -50.0..50.0f64, direction in -3.1..3.1f64,
            length in 10.0..25.0f64, toe_y in 0.0..3.0f64, heel_up in 0.0..9.0f64,
            moved_x in -1.5..1.5f64, moved_z in -1.5..1.5f64, turned in -0.1..0.1f64,
            rolled in -1.0..1.0f64,
            shift_x in -5.0..5.0f64, shift_z in -5.0..5.0f64, yaw in -0.3..0.3f64,
            longer in -1.0..1.0f64,
        ) {
            let [heel, toe] = foot(Vector2::new(x, z), direction, length, toe_y, heel_up);
            let shift = FootShift { heel: Vector2::new(shift_x, shift_z), yaw, longer };
            let was = shift.apply(&heel, &toe);
            let [heel, toe] = foot(
                Vector2::new(x + moved_x, z + moved_z),
                direction + turned,
                length,
                toe_y,
                (heel_up + rolled).max(0.0),
            );
            for held in [[true, false], [false, true], [true, true]] {
                let next = shift.holding(&heel, &toe, held, was, extent(&heel, &toe).1);
                let at = next.apply(&heel, &toe);
                let heights = next.heights(&heel, &toe);
                for k in (0..2).filter(|&k| held[k]) {
                    let moved = (at[k] - was[k]).norm();
                    let allowed = if held == [true, true] { PLANT_PITCH_CM } else { 0.0 };
                    proptest::prop_assert!(moved <= allowed + 1e-9, "{held:?} point {k} moved {moved}");
                }
                let apart = (point(at[1], heights[1]) - point(at[0], heights[0])).norm();
                proptest::prop_assert!((apart - length).abs() < 1e-6, "{held:?}: {apart} vs {length}");
            }
        }
    }

    proptest::proptest! {
        /// Around any path of bounded steps, discs that hold it (of random sizes and offsets,
        /// some barely): the path found goes through every disc with no step over the limit,
        /// from a start far outside.
        #[test]
        fn a_path_is_found_through_discs_a_path_fits(
            steps in proptest::collection::vec((-3.2..3.2f64, 0.0..0.25f64), 2..300),
            sizes in proptest::collection::vec((0.0..1.0f64, 0.0..1.0f64, -3.2..3.2f64), 300),
            start_x in -30.0..30.0f64, start_z in -30.0..30.0f64,
        ) {
            let mut at = Vector2::zeros();
            let mut discs = Vec::new();
            for (k, (heading, length)) in steps.iter().enumerate() {
                at += turn(Vector2::new(*length, 0.0), *heading);
                let (radius, inside, side) = sizes[k];
                let radius = 0.05 + 20.0 * radius * radius;
                let centre = at + turn(Vector2::new(radius * inside, 0.0), side);
                discs.push((centre, radius));
            }
            let path = path_through_discs(&discs, Vector2::new(start_x, start_z), 0.3);
            for (k, (point, (centre, radius))) in path.iter().zip(&discs).enumerate() {
                proptest::prop_assert!((point - centre).norm() <= radius + 1e-6, "point {k} outside");
                if k > 0 {
                    let step = (point - path[k - 1]).norm();
                    proptest::prop_assert!(step <= 0.3 + 1e-6, "step {k}: {step}");
                }
            }
        }
    }

    #[test]
    fn a_heel_released_from_a_flat_hold_rises_smoothly() {
        // Heel and toe touch for 40 frames; from frame 20 the motion rolls the foot onto its
        // toe (the heel 0.8 cm higher every frame) while the source still counts the heel in
        // contact until frame 30: the held foot stays nearly flat (its extent follows the
        // motion's low-passed at the network output's 1 Hz, by PLANT_PITCH_CM a frame). From
        // frame 31 only the toe is held, and the held heel must rise to the motion's without
        // a jump: returning the extent 1 cm a frame had lifted it 2.6 cm in one frame here
        // (this easing: at most 1.4).
        let frames = 40;
        let heel_up: Vec<f64> = (0..frames)
            .map(|t: usize| 3.0 + 0.8 * t.saturating_sub(20) as f64)
            .collect();
        let feet: Vec<[Vector3<f64>; 2]> = heel_up
            .iter()
            .map(|&up| foot(Vector2::new(3.0, -4.0), 0.4, 20.0, 0.0, up))
            .collect();
        let motion = foot_under_a_still_hip(&feet, (0..frames).map(|t| [t <= 30, true]).collect());
        let shifts = motion.held_shifts(0..frames, 1.0);
        let heel_height = |t: usize| shifts[t].heights(&feet[t][0], &feet[t][1])[0];
        // Held behind the motion's heel when it is released.
        assert!(heel_up[30] - heel_height(30) > 2.0, "{}", heel_height(30));
        for t in 30..frames - 1 {
            let rise = heel_height(t + 1) - heel_height(t);
            assert!(
                rise < 1.6,
                "frame {t}: the heel rises {rise} cm (the motion's: 0.8)"
            );
        }
        // It reaches the motion's pitch, and the toe stays held.
        let last = frames - 1;
        assert!((heel_height(last) - feet[last][0].y).abs() < 1e-9);
        let toe = |t: usize| shifts[t].apply(&feet[t][0], &feet[t][1])[1];
        assert!((toe(last) - toe(30)).norm() < 1e-9);
    }

    #[test]
    fn runs_of_flags() {
        let flags = [true, true, false, true, false, false, true];
        assert_eq!(runs(flags.into_iter()), vec![0..2, 3..4, 6..7]);
        assert_eq!(runs([false; 3].into_iter()), vec![]);
    }
}
