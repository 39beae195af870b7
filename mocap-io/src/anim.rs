//! Conversions to and from `bvh_anim::Bvh`, for code that already holds one.
//!
//! bvh_anim stores `f32`, so values pass through `f32` on the way there.

use crate::bvh::{Bvh, Channel, Joint};
use crate::error::BvhError;

fn from_anim_channel(channel: bvh_anim::ChannelType) -> Channel {
    use bvh_anim::ChannelType as C;
    match channel {
        C::PositionX => Channel::Xposition,
        C::PositionY => Channel::Yposition,
        C::PositionZ => Channel::Zposition,
        C::RotationX => Channel::Xrotation,
        C::RotationY => Channel::Yrotation,
        C::RotationZ => Channel::Zrotation,
    }
}

impl TryFrom<&bvh_anim::Bvh> for Bvh {
    type Error = BvhError;

    /// Takes bvh_anim's hierarchy and values (widened to `f64`); fails where bvh_anim holds
    /// what a BVH cannot (a name that is not UTF-8, a non-positive frame time).
    fn try_from(source: &bvh_anim::Bvh) -> Result<Bvh, BvhError> {
        let joints = source
            .joints()
            .map(|joint| {
                let name = std::str::from_utf8(joint.data().name().as_ref())
                    .map_err(|_| BvhError::invalid("a joint name is not UTF-8".to_string()))?
                    .to_string();
                let offset = joint.data().offset();
                Ok(Joint {
                    name,
                    parent: joint.data().parent_index(),
                    offset: [offset.x.into(), offset.y.into(), offset.z.into()],
                    channels: joint
                        .data()
                        .channels()
                        .iter()
                        .map(|c| from_anim_channel(c.channel_type()))
                        .collect(),
                    end_site: joint
                        .data()
                        .end_site()
                        .map(|e| [e.x.into(), e.y.into(), e.z.into()]),
                })
            })
            .collect::<Result<Vec<_>, BvhError>>()?;
        let values = source
            .frames()
            .flat_map(|frame| frame.as_slice().iter().map(|&v| f64::from(v)))
            .collect();
        Bvh::new(joints, source.frame_time().as_secs_f64(), values)
    }
}

impl TryFrom<&Bvh> for bvh_anim::Bvh {
    type Error = BvhError;

    /// Goes through BVH text, the one constructor bvh_anim offers. bvh_anim cuts names at
    /// spaces and colons, so a hierarchy with such names is refused rather than renamed.
    fn try_from(source: &Bvh) -> Result<bvh_anim::Bvh, BvhError> {
        if let Some(joint) = source
            .joints()
            .iter()
            .find(|j| j.name.contains(|c: char| c.is_whitespace() || c == ':'))
        {
            return Err(BvhError::invalid(format!(
                "bvh_anim cannot hold the joint name `{}` (it cuts names at spaces and colons)",
                joint.name
            )));
        }
        bvh_anim::from_str(&source.to_text())
            .map_err(|error| BvhError::invalid(format!("bvh_anim refused the file: {error}")))
    }
}
