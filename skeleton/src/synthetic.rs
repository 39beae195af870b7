//! A procedurally generated walk of the reference body: a motion the project makes itself,
//! so that the demo needs no data. Synthetic, and labelled so wherever it is written.
//!
//! Feet follow a gait cycle (60% stance, planted on the floor; 40% swing, an arc to the next
//! step), the hips travel at the speed the steps imply and bob twice a cycle, knees bend
//! forward by two-link IK, arms swing against the legs. The reference body is then fitted to
//! these points by IK, which makes every bone its exact length.

use crate::{Body, Positions, joint};
use nalgebra::Vector3;

/// Seconds of one gait cycle (two steps).
const CYCLE_SECONDS: f64 = 1.1;
/// Centimetres of one step.
const STEP_CM: f64 = 55.0;
/// Share of a cycle a foot stands on the floor.
const STANCE: f64 = 0.6;
/// Height of a swinging foot at the top of its arc, cm.
const LIFT_CM: f64 = 9.0;

/// Where the knee goes: hip and ankle `thigh` and `shin` apart, bent towards `forward`.
fn knee(
    hip: Vector3<f64>,
    ankle: Vector3<f64>,
    thigh: f64,
    shin: f64,
    forward: Vector3<f64>,
) -> Vector3<f64> {
    let to_ankle = ankle - hip;
    let d = to_ankle.norm().clamp(1e-6, thigh + shin - 1e-6);
    let u = to_ankle / to_ankle.norm().max(1e-9);
    let w = (forward - u * forward.dot(&u)).normalize();
    let cos = ((thigh * thigh + d * d - shin * shin) / (2.0 * thigh * d)).clamp(-1.0, 1.0);
    hip + thigh * (cos * u + cos.acos().sin() * w)
}

/// A walk along +Z of `seconds` at 60 fps: canonical joint positions per frame, cm. A
/// motion the project makes itself, for demos and tests that need no data.
pub fn synthetic_walk(seconds: f64) -> Vec<Positions> {
    let body = Body::reference();
    let tpose = body.tpose();
    let lengths = body.lengths();
    let frames = (seconds * 60.0).round() as usize;
    let speed = 2.0 * STEP_CM / CYCLE_SECONDS;
    let forward = Vector3::z();
    // Lower than standing, so that the leg reaches a step ahead and behind with its knee bent.
    let hips_height = 0.86 * tpose[joint::HIPS].y;
    (0..frames)
        .map(|f| {
            let t = f as f64 / 60.0;
            let bob = 1.2 * (2.0 * std::f64::consts::TAU * t / CYCLE_SECONDS).cos();
            let hips = Vector3::new(0.0, hips_height + bob, speed * t);
            let mut pose = tpose.map(|p| p - tpose[joint::HIPS] + hips);
            // Legs: the left starts its cycle at 0, the right half a cycle later.
            for (side, offset) in [(0usize, 0.0), (1usize, 0.5)] {
                let [up, leg, foot, toe] = joint::LEGS[side];
                let cycles = t / CYCLE_SECONDS + offset;
                let (k, phase) = (cycles.floor(), cycles.fract());
                // The foot lands for cycle k under mid-stance hips.
                let contact = |k: f64| speed * CYCLE_SECONDS * (k - offset + 0.5 * STANCE);
                let (z, lift) = if phase < STANCE {
                    (contact(k), 0.0)
                } else {
                    let s = (phase - STANCE) / (1.0 - STANCE);
                    let ease = 0.5 * (1.0 - (std::f64::consts::PI * s).cos());
                    (
                        contact(k) + (contact(k + 1.0) - contact(k)) * ease,
                        LIFT_CM * (std::f64::consts::PI * s).sin(),
                    )
                };
                let ankle = Vector3::new(tpose[foot].x, tpose[foot].y + lift, z);
                pose[foot] = ankle;
                pose[toe] = ankle + (tpose[toe] - tpose[foot]);
                pose[leg] = knee(pose[up], ankle, lengths[leg], lengths[foot], forward);
            }
            // Arms hang and swing against the legs, elbows a little bent.
            let swing = 0.35 * (std::f64::consts::TAU * t / CYCLE_SECONDS).sin();
            for (side, sign) in [(0, 1.0), (1, -1.0)] {
                let [arm, fore_arm, hand, hand_end] = joint::ARMS[side];
                let angle = -sign * swing;
                let out = sign * tpose[arm].x.signum() * 0.12;
                let direction = |a: f64| Vector3::new(out, -a.cos(), a.sin()).normalize();
                pose[fore_arm] = pose[arm] + lengths[fore_arm] * direction(angle);
                pose[hand] = pose[fore_arm] + lengths[hand] * direction(angle + 0.35);
                pose[hand_end] = pose[hand] + lengths[hand_end] * direction(angle + 0.35);
            }
            pose
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_skeleton::{CONTACT_JOINTS, PARENTS, foot_contacts};

    #[test]
    fn the_walk_keeps_the_legs_bones_and_plants_its_feet() {
        let walk = synthetic_walk(4.0);
        let body = Body::reference();
        for pose in &walk {
            for j in [
                joint::LEFT_LEG,
                joint::LEFT_FOOT,
                joint::RIGHT_LEG,
                joint::RIGHT_FOOT,
            ] {
                let length = (pose[j] - pose[PARENTS[j].unwrap()]).norm();
                assert!(
                    (length - body.lengths()[j]).abs() < 1e-6,
                    "joint {j}: {length}"
                );
            }
        }
        // Each foot stands exactly still for most of each cycle, and Holden's rule sees it.
        let contacts = foot_contacts(&walk);
        for (k, &j) in CONTACT_JOINTS.iter().enumerate() {
            let still = (0..walk.len() - 1)
                .filter(|&t| (walk[t + 1][j] - walk[t][j]).norm() == 0.0)
                .count();
            assert!(
                still as f64 > 0.5 * walk.len() as f64,
                "foot point {k}: still {still} frames"
            );
            let planted = contacts.iter().filter(|c| c[k]).count();
            assert!(
                planted >= still,
                "foot point {k}: {planted} contact frames, {still} still"
            );
        }
        // It walks: about 109 cm/s forward.
        let travel = walk[walk.len() - 1][joint::HIPS].z - walk[0][joint::HIPS].z;
        assert!(
            (travel / 4.0 - 2.0 * STEP_CM / CYCLE_SECONDS).abs() < 2.0,
            "{travel}"
        );
    }
}
