//! A skeleton animated: local translation and rotation of every joint at every frame.

use mocap_io::Bvh;
use nalgebra::{UnitQuaternion, Vector3};

use crate::euler;
use crate::skeleton::rotation_axes_checked;
use crate::{Skeleton, SkeletonError};

/// A motion: for each frame and joint, the local translation (the joint's offset, or the values
/// of its position channels) and local rotation, at `fps` frames per second.
///
/// Frames are stored one after the other, `joint + frame * joint_count`.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    skeleton: Skeleton,
    fps: f64,
    translations: Vec<Vector3<f64>>,
    rotations: Vec<UnitQuaternion<f64>>,
}

/// The largest turn (radians) of any joint between two frames that [`Motion::resample_frames`]
/// interpolates: two thirds of a half turn, 2,880 degrees a second at 24 fps, faster than
/// any limb of a captured body turns. Past it the frames are a jump ([`Motion::jumps`]): a
/// cut between takes joined in one file, or a joint flipping in the capture (CMU's clips
/// flip a toe by a half turn and twist a forearm by 120 to 170 degrees in a frame).
pub const JUMP_TURN_RADIANS: f64 = 2.0 * std::f64::consts::PI / 3.0;

/// Frame rates within 0.1% of a whole number are that number: `Frame Time: 0.0333333` is
/// 30 fps, not 30.00003 (which would drop a frame when resampled).
fn snap_fps(fps: f64) -> f64 {
    let whole = fps.round();
    if whole > 0.0 && (fps - whole).abs() < 1e-3 * fps {
        whole
    } else {
        fps
    }
}

impl Motion {
    /// A motion from its parts (frame-major, one entry per joint per frame).
    ///
    /// # Panics
    /// When the arrays do not hold a whole number of frames, or `fps` is not positive.
    #[track_caller]
    pub fn new(
        skeleton: Skeleton,
        fps: f64,
        translations: Vec<Vector3<f64>>,
        rotations: Vec<UnitQuaternion<f64>>,
    ) -> Motion {
        assert!(fps > 0.0 && fps.is_finite(), "fps must be positive");
        assert!(
            translations.len() == rotations.len() && translations.len() % skeleton.len() == 0,
            "a motion needs one translation and one rotation per joint per frame"
        );
        Motion {
            skeleton,
            fps,
            translations,
            rotations,
        }
    }

    /// Reads a BVH's frames, multiplying lengths by `unit` (centimetres per file unit).
    ///
    /// Position channels replace the joint's offset as its local translation (the reading of
    /// MotionBuilder and Blender; SPEC.md). Frame rates within 0.1% of a whole number are
    /// rounded to it.
    pub fn from_bvh(bvh: &Bvh, unit: f64) -> Result<Motion, SkeletonError> {
        let skeleton = Skeleton::from_bvh(bvh, unit)?;
        let axes: Vec<Vec<usize>> = bvh
            .joints()
            .iter()
            .map(rotation_axes_checked)
            .collect::<Result<_, _>>()?;
        let n = skeleton.len();
        let frames = bvh.frame_count();
        let mut translations = Vec::with_capacity(n * frames);
        let mut rotations = Vec::with_capacity(n * frames);
        let mut angles = Vec::with_capacity(3);
        for frame in 0..frames {
            for (j, joint) in bvh.joints().iter().enumerate() {
                let values = bvh.joint_values(frame, j);
                let mut translation = skeleton.offsets()[j];
                angles.clear();
                for (channel, &value) in joint.channels.iter().zip(values) {
                    if channel.is_rotation() {
                        angles.push(value);
                    } else {
                        translation[channel.axis()] = value * unit;
                    }
                }
                translations.push(translation);
                rotations.push(euler::compose(&axes[j], &angles));
            }
        }
        Ok(Motion {
            skeleton,
            fps: snap_fps(bvh.fps()),
            translations,
            rotations,
        })
    }

    /// The motion as a BVH in the skeleton's channel layout, lengths divided by `unit`.
    ///
    /// Position channels get the local translations; rotation channels the Euler angles of the
    /// local rotations in the layout's order. A joint with fewer than three rotation channels
    /// keeps only what its axes can express, so write edited motions from a skeleton
    /// [`Skeleton::with_standard_layout`].
    ///
    /// The OFFSET of an axis that has a position channel is written as 0: such a channel
    /// replaces the offset (MotionBuilder, Blender), while three.js's BVHLoader adds it, and
    /// only a zero offset reads the same both ways.
    pub fn to_bvh(&self, unit: f64) -> Bvh {
        let skeleton = &self.skeleton;
        let mut joints = skeleton.bvh_joints(unit);
        for joint in &mut joints {
            for channel in joint.channels.clone().iter().filter(|c| !c.is_rotation()) {
                joint.offset[channel.axis()] = 0.0;
            }
        }
        let axes: Vec<Vec<usize>> = joints
            .iter()
            .map(|j| rotation_axes_checked(j).expect("the skeleton was checked when built"))
            .collect();
        let channel_count: usize = joints.iter().map(|j| j.channels.len()).sum();
        let mut values = Vec::with_capacity(channel_count * self.frame_count());
        for frame in 0..self.frame_count() {
            for (j, joint) in joints.iter().enumerate() {
                let index = j + frame * skeleton.len();
                let angles = euler::decompose(&axes[j], &self.rotations[index]);
                let mut next_angle = angles.iter();
                for channel in &joint.channels {
                    values.push(if channel.is_rotation() {
                        *next_angle.next().expect("one angle per rotation channel")
                    } else {
                        self.translations[index][channel.axis()] / unit
                    });
                }
            }
        }
        Bvh::new(joints, 1.0 / self.fps, values).expect("a motion holds finite values")
    }

    /// The skeleton.
    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    /// Frames per second.
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.translations.len() / self.skeleton.len()
    }

    /// Seconds from the first frame to the last.
    pub fn duration(&self) -> f64 {
        self.frame_count().saturating_sub(1) as f64 / self.fps
    }

    /// Local translations of every joint at `frame`.
    pub fn translations(&self, frame: usize) -> &[Vector3<f64>] {
        let n = self.skeleton.len();
        &self.translations[frame * n..(frame + 1) * n]
    }

    /// Local rotations of every joint at `frame`.
    pub fn rotations(&self, frame: usize) -> &[UnitQuaternion<f64>] {
        let n = self.skeleton.len();
        &self.rotations[frame * n..(frame + 1) * n]
    }

    /// Local translations of `frame`, for editing (the root's is its global position).
    pub fn translations_mut(&mut self, frame: usize) -> &mut [Vector3<f64>] {
        let n = self.skeleton.len();
        &mut self.translations[frame * n..(frame + 1) * n]
    }

    /// Local rotations of `frame`, for editing.
    pub fn rotations_mut(&mut self, frame: usize) -> &mut [UnitQuaternion<f64>] {
        let n = self.skeleton.len();
        &mut self.rotations[frame * n..(frame + 1) * n]
    }

    /// World positions of every joint at every frame: `result[frame][joint]`.
    pub fn world_positions(&self) -> Vec<Vec<Vector3<f64>>> {
        let n = self.skeleton.len();
        let mut world = vec![UnitQuaternion::identity(); n];
        (0..self.frame_count())
            .map(|f| {
                let mut positions = vec![Vector3::zeros(); n];
                self.skeleton.forward_kinematics_into(
                    self.translations(f),
                    self.rotations(f),
                    &mut positions,
                    &mut world,
                );
                positions
            })
            .collect()
    }

    /// World positions and rotations of every joint at one frame.
    pub fn pose(&self, frame: usize) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>) {
        self.skeleton
            .forward_kinematics(self.translations(frame), self.rotations(frame))
    }

    /// The motion at another frame rate: translations interpolated linearly, rotations by
    /// slerp, over the same duration (the last frame at or before the source's last).
    pub fn resample(&self, fps: f64) -> Motion {
        let frames = self.frame_count();
        // A tiny tolerance keeps the last frame when the durations agree to rounding.
        let count = if frames == 0 {
            0
        } else {
            ((frames - 1) as f64 * fps / self.fps + 1e-6).floor() as usize + 1
        };
        self.resample_frames(fps, count)
    }

    /// The jumps of the motion, in order: each frame f where some joint stands turned by
    /// more than [`JUMP_TURN_RADIANS`] from frame f - 1, with those joints (skeleton
    /// indices). No captured body turns that far in a frame: a jump is a cut between takes,
    /// a reset to a rest pose, or a joint flipping in the capture.
    pub fn jumps(&self) -> Vec<(usize, Vec<usize>)> {
        let n = self.skeleton.len();
        (1..self.frame_count())
            .filter_map(|f| {
                let before = &self.rotations[(f - 1) * n..f * n];
                let after = &self.rotations[f * n..(f + 1) * n];
                let joints: Vec<usize> = (0..n)
                    .filter(|&j| before[j].angle_to(&after[j]) > JUMP_TURN_RADIANS)
                    .collect();
                (!joints.is_empty()).then_some((f, joints))
            })
            .collect()
    }

    /// `count` frames at `fps`, frame k at time k / fps; times past the last frame hold it.
    /// For writing a result back at a clip's own rate and frame count, which a round trip
    /// through 60 fps can shorten by a frame (an even count at 120 fps).
    ///
    /// Across a jump ([`Motion::jumps`]: some joint turned by more than
    /// [`JUMP_TURN_RADIANS`] between two frames) nothing is interpolated: a time between
    /// takes the nearer frame (the earlier at the midpoint), not a pose halfway through a
    /// turn that never happened. Interpolated across a cut, a CMU clip's last take ended with
    /// its feet 12 cm under the floor at 120 fps.
    pub fn resample_frames(&self, fps: f64, count: usize) -> Motion {
        assert!(fps > 0.0 && fps.is_finite(), "fps must be positive");
        let n = self.skeleton.len();
        let frames = self.frame_count();
        if frames == 0 {
            return Motion {
                fps,
                ..self.clone()
            };
        }
        let jumps: Vec<usize> = self.jumps().into_iter().map(|(f, _)| f).collect();
        let mut translations = Vec::with_capacity(count * n);
        let mut rotations = Vec::with_capacity(count * n);
        for k in 0..count {
            let source = (k as f64 * self.fps / fps).min((frames - 1) as f64);
            let before = (source.floor() as usize).min(frames - 1);
            let after = (before + 1).min(frames - 1);
            let mut t = source - before as f64;
            if jumps.binary_search(&(before + 1)).is_ok() {
                t = if t <= 0.5 { 0.0 } else { 1.0 };
            }
            for j in 0..n {
                let (a, b) = (j + before * n, j + after * n);
                translations.push(self.translations[a].lerp(&self.translations[b], t));
                rotations.push(
                    self.rotations[a]
                        .try_slerp(&self.rotations[b], t, 1e-12)
                        // Opposite rotations have no unique path; keep the earlier one.
                        .unwrap_or(self.rotations[a]),
                );
            }
        }
        Motion {
            skeleton: self.skeleton.clone(),
            fps,
            translations,
            rotations,
        }
    }
}
