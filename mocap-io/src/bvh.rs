//! The in-memory BVH: a joint hierarchy and a table of channel values.

use crate::error::BvhError;

/// One animated degree of freedom of a joint, as named in a `CHANNELS` line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Translation along the parent frame's x axis (file units).
    Xposition,
    /// Translation along the parent frame's y axis (file units).
    Yposition,
    /// Translation along the parent frame's z axis (file units).
    Zposition,
    /// Rotation about the x axis (degrees).
    Xrotation,
    /// Rotation about the y axis (degrees).
    Yrotation,
    /// Rotation about the z axis (degrees).
    Zrotation,
}

impl Channel {
    /// All six channels, positions first.
    pub const ALL: [Channel; 6] = [
        Channel::Xposition,
        Channel::Yposition,
        Channel::Zposition,
        Channel::Xrotation,
        Channel::Yrotation,
        Channel::Zrotation,
    ];

    /// The name as written in a BVH file (`Xposition`, ..., `Zrotation`).
    pub fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    /// Parses a channel name, ignoring ASCII case (`xrotation` is `Xrotation`).
    pub fn from_name(name: &str) -> Option<Channel> {
        Channel::ALL
            .into_iter()
            .find(|channel| channel.name().eq_ignore_ascii_case(name))
    }

    /// True for `Xrotation`, `Yrotation` and `Zrotation`.
    pub fn is_rotation(self) -> bool {
        matches!(
            self,
            Channel::Xrotation | Channel::Yrotation | Channel::Zrotation
        )
    }

    /// The axis the channel acts along or about: 0 for x, 1 for y, 2 for z.
    pub fn axis(self) -> usize {
        match self {
            Channel::Xposition | Channel::Xrotation => 0,
            Channel::Yposition | Channel::Yrotation => 1,
            Channel::Zposition | Channel::Zrotation => 2,
        }
    }
}

/// One `ROOT` or `JOINT` of the hierarchy.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// The name as written after `ROOT`/`JOINT`, spaces and colons included.
    pub name: String,
    /// Index of the parent joint in [`Bvh::joints`]; `None` for the root.
    pub parent: Option<usize>,
    /// The `OFFSET` from the parent, in file units.
    pub offset: [f64; 3],
    /// The channels in the order the file lists them (and the frame values follow).
    pub channels: Vec<Channel>,
    /// The `OFFSET` of this joint's `End Site`, if it has one.
    pub end_site: Option<[f64; 3]>,
}

/// A whole BVH file: the hierarchy in depth-first order and one row of values per frame.
///
/// Invariants, checked by [`Bvh::new`] and by the reader: exactly one root (joint 0), every
/// parent listed before its children in depth-first pre-order (the order the file is written
/// in), unique names that read back as written (not empty, no line break, no surrounding
/// white space, no final `{`), finite offsets and values, a positive finite frame time, and
/// `frame_count * channel_count` values.
#[derive(Clone, Debug, PartialEq)]
pub struct Bvh {
    joints: Vec<Joint>,
    channel_starts: Vec<usize>,
    channel_count: usize,
    frame_time: f64,
    values: Vec<f64>,
}

impl Bvh {
    /// Builds a BVH from its parts, checking every invariant listed on the type.
    ///
    /// `values` holds the frames one after the other, each with the channels of every joint in
    /// joint order. `frame_time` is in seconds.
    pub fn new(joints: Vec<Joint>, frame_time: f64, values: Vec<f64>) -> Result<Bvh, BvhError> {
        validate_hierarchy(&joints)?;
        if !(frame_time.is_finite() && frame_time > 0.0) {
            return Err(BvhError::invalid(format!(
                "frame time must be positive and finite, got {frame_time}"
            )));
        }
        let channel_starts = channel_starts(&joints);
        let channel_count = joints.iter().map(|j| j.channels.len()).sum::<usize>();
        if channel_count == 0 && !values.is_empty() {
            return Err(BvhError::invalid(
                "values given for a hierarchy without channels".to_string(),
            ));
        }
        if channel_count > 0 && values.len() % channel_count != 0 {
            return Err(BvhError::invalid(format!(
                "{} values is not a whole number of frames of {channel_count} channels",
                values.len()
            )));
        }
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            return Err(BvhError::invalid(format!(
                "value {} of frame {} is not finite",
                index % channel_count.max(1),
                index / channel_count.max(1)
            )));
        }
        Ok(Bvh {
            joints,
            channel_starts,
            channel_count,
            frame_time,
            values,
        })
    }

    /// Used by the reader, which has checked everything already as it went.
    pub(crate) fn from_checked_parts(joints: Vec<Joint>, frame_time: f64, values: Vec<f64>) -> Bvh {
        let channel_starts = channel_starts(&joints);
        let channel_count = joints.iter().map(|j| j.channels.len()).sum();
        Bvh {
            joints,
            channel_starts,
            channel_count,
            frame_time,
            values,
        }
    }

    /// The joints in depth-first order; joint 0 is the root.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// The index of the joint with this exact name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.values
            .len()
            .checked_div(self.channel_count)
            .unwrap_or(0)
    }

    /// Number of channels of one frame (the sum over joints).
    pub fn channel_count(&self) -> usize {
        self.channel_count
    }

    /// Index within a frame of the first channel of `joint`.
    pub fn channel_start(&self, joint: usize) -> usize {
        self.channel_starts[joint]
    }

    /// Seconds between frames.
    pub fn frame_time(&self) -> f64 {
        self.frame_time
    }

    /// Frames per second (`1 / frame_time`).
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time
    }

    /// The values of frame `index`, one per channel in joint order.
    pub fn frame(&self, index: usize) -> &[f64] {
        &self.values[index * self.channel_count..(index + 1) * self.channel_count]
    }

    /// The values of one joint's channels at one frame.
    pub fn joint_values(&self, frame: usize, joint: usize) -> &[f64] {
        let start = frame * self.channel_count + self.channel_starts[joint];
        &self.values[start..start + self.joints[joint].channels.len()]
    }

    /// Every value, frame after frame.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Every value, frame after frame, for editing in place. The writer refuses non-finite
    /// values, so keep them finite.
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.values
    }
}

fn channel_starts(joints: &[Joint]) -> Vec<usize> {
    joints
        .iter()
        .scan(0, |next, joint| {
            let start = *next;
            *next += joint.channels.len();
            Some(start)
        })
        .collect()
}

/// Why a name could not be written so that it reads back the same, if it could not: the reader
/// takes a name as the rest of its line, without surrounding blanks or a final `{`.
fn name_problem(name: &str) -> Option<&'static str> {
    if name.trim().is_empty() {
        Some("is empty")
    } else if name.contains(['\n', '\r']) {
        Some("holds a line break")
    } else if name.starts_with([' ', '\t', '\x0b', '\x0c']) || name != name.trim_end() {
        Some("starts or ends with white space")
    } else if name.ends_with('{') {
        Some("ends with `{`")
    } else {
        None
    }
}

fn validate_hierarchy(joints: &[Joint]) -> Result<(), BvhError> {
    if joints.is_empty() {
        return Err(BvhError::invalid("a BVH needs a root joint".to_string()));
    }
    // The file format lists joints depth-first; the frame values follow that order, so any
    // other order could not be written back. The stack holds the path from the root.
    let mut stack: Vec<usize> = Vec::new();
    let mut names = std::collections::HashSet::new();
    for (index, joint) in joints.iter().enumerate() {
        if let Some(problem) = name_problem(&joint.name) {
            return Err(BvhError::invalid(format!(
                "joint {index} name {:?} {problem}",
                joint.name
            )));
        }
        if !names.insert(joint.name.as_str()) {
            return Err(BvhError::invalid(format!(
                "joint name `{}` appears twice",
                joint.name
            )));
        }
        let finite = joint.offset.iter().chain(joint.end_site.iter().flatten());
        if finite.into_iter().any(|v| !v.is_finite()) {
            return Err(BvhError::invalid(format!(
                "joint `{}` has a non-finite offset",
                joint.name
            )));
        }
        match joint.parent {
            None if index == 0 => {}
            None => {
                return Err(BvhError::invalid(format!(
                    "joint `{}` is a second root; a BVH has one",
                    joint.name
                )));
            }
            Some(parent) => {
                while stack.last().is_some_and(|&top| top != parent) {
                    stack.pop();
                }
                if stack.is_empty() {
                    return Err(BvhError::invalid(format!(
                        "joint `{}` is not in depth-first order under its parent {parent}",
                        joint.name
                    )));
                }
            }
        }
        stack.push(index);
    }
    Ok(())
}
