//! mocap-io's conversions to and from `bvh_anim::Bvh` (feature `bvh_anim`).

use mocap_io::Bvh;

const CLIP: &str = "HIERARCHY
ROOT Hips
{
  OFFSET 0 90 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT LeftUpLeg
  {
    OFFSET 10 -5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -40 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
1.5 90 -2.25 10 20 30 -45 0.5 12
2.5 91 -3.25 11 21 31 -44 0.25 13
";

#[test]
fn bvh_anim_round_trip_keeps_hierarchy_and_values() {
    let ours = Bvh::parse(CLIP).unwrap();
    let theirs = bvh_anim::Bvh::try_from(&ours).unwrap();
    let back = Bvh::try_from(&theirs).unwrap();
    assert_eq!(back.joints(), ours.joints());
    // These values are exact in f32, so they survive bvh_anim's f32 storage.
    assert_eq!(back.values(), ours.values());
    assert!((back.frame_time() - ours.frame_time()).abs() < 1e-7);
}

#[test]
fn names_bvh_anim_cannot_hold_are_refused_not_renamed() {
    let ours = Bvh::parse(&CLIP.replace("LeftUpLeg", "mixamorig:Left Up Leg")).unwrap();
    let error = bvh_anim::Bvh::try_from(&ours).unwrap_err();
    assert!(
        error.to_string().contains("mixamorig:Left Up Leg"),
        "{error}"
    );
}
