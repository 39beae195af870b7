//! A rig's limbs read from its structure alone, for rigs whose joint names do not say which
//! joint is which (`bone_07`, names in another language, a converter's `joint12`).
//!
//! - Limbs are long branches that mirror each other: two branches leaving one joint, each at
//!   least [`LIMB_SHARE`] of the rig's longest chain, whose lengths agree to [`MIRROR_SLACK`].
//!   Fingers and toes are far shorter, so they never pair as limbs.
//! - The legs are the pair that leaves the rig nearest its root; the arms the next pair,
//!   outside the legs. The hips are the legs' fork, the chest the arms'.
//! - Down each limb, the thigh and shin (upper arm and forearm) are the two neighbouring bones
//!   that split the chain most like the reference body's: hip link or clavicle before them,
//!   foot or hand after. They give hip, knee and ankle (shoulder, elbow and wrist), whatever
//!   helpers of no length come between.
//! - Left and right: up is hips to chest, ahead is where the feet point (ankle to toe), and
//!   the left limb is the one on the side of up x ahead, as on the canonical body (Y up,
//!   facing +Z, left +X). This is the one thing read from positions, from the rest pose, or
//!   from a pose of the rig where the rest pose lies folded on a line.

use nalgebra::{UnitQuaternion, Vector3};

use super::{Arm, Leg, Limbs, Pose, Wrist};
use crate::Skeleton;

/// The share of the rig's longest chain (root to furthest end) a branch must reach to be a
/// limb: legs are about 0.6 of it and arms 0.5; a finger or a toe under 0.15.
const LIMB_SHARE: f64 = 0.3;

/// How much the two branches of a pair of limbs may differ in length, as a share of the
/// longer: captured bodies are not exactly symmetric (the reference's hands differ by 12%).
const MIRROR_SLACK: f64 = 0.15;

/// How clearly a pose must tell left from right: the sine of the angle between the left
/// limb's side and up x ahead must be at least this.
const SIDEDNESS: f64 = 0.2;

/// The rig's tree with the lengths the reading needs.
struct Tree<'a> {
    skeleton: &'a Skeleton,
    /// Length of the bone into each joint (its offset).
    length: Vec<f64>,
    /// Length of each joint's End Site, 0 where it has none.
    end: Vec<f64>,
    /// Longest distance down the tree from each joint to an end (a leaf joint or End Site).
    reach: Vec<f64>,
    /// Joints above each joint.
    depth: Vec<usize>,
}

impl<'a> Tree<'a> {
    fn new(skeleton: &'a Skeleton) -> Tree<'a> {
        let n = skeleton.len();
        let length: Vec<f64> = skeleton.offsets().iter().map(|o| o.norm()).collect();
        let end: Vec<f64> = skeleton
            .end_sites()
            .iter()
            .map(|e| e.map_or(0.0, |e| e.norm()))
            .collect();
        // Joints are in depth-first order: every child comes after its parent.
        let mut reach = end.clone();
        for j in (1..n).rev() {
            let p = skeleton.parents()[j].expect("only joint 0 is a root");
            reach[p] = reach[p].max(length[j] + reach[j]);
        }
        let depth = (0..n).map(|j| skeleton.ancestors(j).count() - 1).collect();
        Tree {
            skeleton,
            length,
            end,
            reach,
            depth,
        }
    }

    /// How far a branch reaches from its parent: the bone into `child` and beyond.
    fn branch(&self, child: usize) -> f64 {
        self.length[child] + self.reach[child]
    }

    /// The chain down from `child` along its furthest-reaching branch, to its last joint.
    fn main_chain(&self, child: usize) -> Vec<usize> {
        let mut chain = vec![child];
        let mut at = child;
        loop {
            let next = self.skeleton.children(at).max_by(|&a, &b| {
                self.branch(a)
                    .total_cmp(&self.branch(b))
                    // Equal branches: the first listed.
                    .then(b.cmp(&a))
            });
            match next {
                Some(c) => {
                    chain.push(c);
                    at = c;
                }
                None => return chain,
            }
        }
    }

    /// How much a pair's branches differ in length, as a share of the longer.
    fn mismatch(&self, pair: &Pair) -> f64 {
        let [a, b] = pair.branches.map(|c| self.branch(c));
        (a - b).abs() / a.max(b)
    }

    fn is_within(&self, joint: usize, top: usize) -> bool {
        self.skeleton.ancestors(joint).any(|a| a == top)
    }

    fn name(&self, joint: usize) -> &str {
        &self.skeleton.names()[joint]
    }
}

/// Two branches leaving `fork` that mirror each other.
#[derive(Clone, Copy, Debug)]
struct Pair {
    fork: usize,
    branches: [usize; 2],
}

fn mirrored_pairs(tree: &Tree<'_>) -> Vec<Pair> {
    let longest = tree.reach[0];
    let mut pairs = Vec::new();
    for fork in 0..tree.skeleton.len() {
        let long: Vec<usize> = tree
            .skeleton
            .children(fork)
            .filter(|&c| tree.branch(c) >= LIMB_SHARE * longest)
            .collect();
        for (i, &a) in long.iter().enumerate() {
            for &b in &long[i + 1..] {
                let (la, lb) = (tree.branch(a), tree.branch(b));
                if (la - lb).abs() <= MIRROR_SLACK * la.max(lb) {
                    pairs.push(Pair {
                        fork,
                        branches: [a, b],
                    });
                }
            }
        }
    }
    pairs
}

/// A limb's four stretches, as shares of its length: fork to the upper joint (hip link or
/// clavicle), the two long bones (thigh and shin, upper arm and forearm), and beyond (the foot,
/// the hand).
type Stretches = [f64; 4];

/// The reference body's stretches of its left leg and left arm.
fn reference_stretches() -> (Stretches, Stretches) {
    use crate::canonical::joint;
    let body = crate::Body::reference();
    let shares = |bones: [usize; 4]| {
        let lengths = bones.map(|b| body.length(b));
        let total: f64 = lengths.iter().sum();
        lengths.map(|l| l / total)
    };
    (shares(joint::LEGS[0]), shares(joint::ARMS[0]))
}

/// Down a limb from its fork: the joints at either end of its two long bones and between them
/// (the last `None` where the lower bone ends in the chain's End Site). They are the split of
/// the chain whose four stretches (see [`Stretches`]) are nearest the reference body's, so a
/// long clavicle or a short forearm (CMU's are 20 and 20 cm against a 30 cm upper arm) does not
/// pass for the other bone.
fn long_bones(
    tree: &Tree<'_>,
    chain: &[usize],
    reference: Stretches,
) -> Option<(usize, usize, Option<usize>)> {
    // bones[k] leads from point k to point k + 1 of fork, chain..., End Site.
    let last = *chain.last()?;
    let mut bones: Vec<f64> = chain.iter().map(|&j| tree.length[j]).collect();
    if tree.end[last] > 0.0 {
        bones.push(tree.end[last]);
    }
    let total: f64 = bones.iter().sum();
    let misfit = |upper: usize| {
        let stretches = [
            bones[..upper].iter().sum::<f64>(),
            bones[upper],
            bones[upper + 1],
            bones[upper + 2..].iter().sum::<f64>(),
        ];
        stretches
            .iter()
            .zip(&reference)
            .map(|(s, r)| (s / total - r).powi(2))
            .sum::<f64>()
    };
    // The first bone, fork to limb, is a hip link or a clavicle: never the upper long bone.
    let upper =
        (1..bones.len().checked_sub(1)?).min_by(|&a, &b| misfit(a).total_cmp(&misfit(b)))?;
    // Point k is the fork for k = 0, else chain[k - 1].
    Some((
        chain[upper - 1],
        chain[upper],
        chain.get(upper + 1).copied(),
    ))
}

/// The limbs of a rig from its structure, left first; `pose` as for
/// [`crate::JointMap::guess_in_pose`]. The error says what was not found.
pub(super) fn limbs(skeleton: &Skeleton, pose: Option<Pose<'_>>) -> Result<Limbs, String> {
    let tree = Tree::new(skeleton);
    if tree.reach[0] <= 0.0 {
        return Err("every bone has length zero".to_string());
    }
    let pairs = mirrored_pairs(&tree);
    // Nearest the root first, then the most alike.
    let first = |candidates: &mut dyn Iterator<Item = Pair>| {
        candidates.min_by(|a, b| {
            tree.depth[a.fork]
                .cmp(&tree.depth[b.fork])
                .then(tree.mismatch(a).total_cmp(&tree.mismatch(b)))
        })
    };
    let holds_a_pair = |branch: usize| pairs.iter().any(|q| tree.is_within(q.fork, branch));
    // A spine as long as a leg pairs with it at the hips; it holds the arms, a leg does not.
    let legs = first(
        &mut pairs
            .iter()
            .copied()
            .filter(|p| !p.branches.iter().any(|&b| holds_a_pair(b))),
    )
    .ok_or("no two long branches of equal length leave one joint (no pair of legs)")?;
    let inside_legs = |j: usize| legs.branches.iter().any(|&b| tree.is_within(j, b));
    let arms = first(
        &mut pairs
            .iter()
            .copied()
            .filter(|p| p.fork != legs.fork && !inside_legs(p.fork)),
    )
    .ok_or_else(|| {
        format!(
            "the legs leave `{}`, and no second pair of long branches (the arms) leaves \
                 another joint",
            tree.name(legs.fork)
        )
    })?;
    let (leg_stretches, arm_stretches) = reference_stretches();
    let read_leg = |branch: usize| -> Result<Leg, String> {
        let chain = tree.main_chain(branch);
        match long_bones(&tree, &chain, leg_stretches) {
            Some((hip, knee, Some(ankle))) => Ok(Leg { hip, knee, ankle }),
            _ => Err(format!(
                "the leg down from `{}` has no thigh, shin and foot",
                tree.name(branch)
            )),
        }
    };
    let read_arm = |branch: usize| -> Result<Arm, String> {
        let chain = tree.main_chain(branch);
        match long_bones(&tree, &chain, arm_stretches) {
            Some((shoulder, elbow, wrist)) => Ok(Arm {
                shoulder,
                elbow,
                wrist: wrist.map_or(Wrist::ForearmEnd, Wrist::Joint),
            }),
            None => Err(format!(
                "the arm out from `{}` has no upper arm and forearm",
                tree.name(branch)
            )),
        }
    };
    let leg_pair = [read_leg(legs.branches[0])?, read_leg(legs.branches[1])?];
    let arm_pair = [read_arm(arms.branches[0])?, read_arm(arms.branches[1])?];
    let rest = skeleton.rest_positions();
    let identity = vec![UnitQuaternion::identity(); skeleton.len()];
    let poses = std::iter::once((rest.as_slice(), identity.as_slice())).chain(pose);
    let mut sides = None;
    for (positions, rotations) in poses {
        let ahead_of = |leg: &Leg| toe_point(skeleton, positions, rotations, leg.ankle);
        let (Some(ahead_a), Some(ahead_b)) = (ahead_of(&leg_pair[0]), ahead_of(&leg_pair[1]))
        else {
            return Err(
                "left cannot be told from right: the feet have no toe or End Site to say \
                 which way the rig faces"
                    .to_string(),
            );
        };
        let up = positions[arms.fork] - positions[legs.fork];
        let ahead = ahead_a - positions[leg_pair[0].ankle] + ahead_b - positions[leg_pair[1].ankle];
        let level = ahead - up * (ahead.dot(&up) / up.norm_squared().max(1e-24));
        let left = up.cross(&level);
        // A pose folded on a line (up and ahead one way) says nothing here: try the next.
        if left.norm() < SIDEDNESS * up.norm() * ahead.norm() {
            continue;
        }
        let first_is_left = |a: Vector3<f64>, b: Vector3<f64>| {
            let across = a - b;
            let sine = across.dot(&left) / (across.norm() * left.norm()).max(1e-24);
            (sine.abs() >= SIDEDNESS).then_some(sine > 0.0)
        };
        let legs_side = first_is_left(positions[leg_pair[0].hip], positions[leg_pair[1].hip]);
        let arms_side = first_is_left(
            positions[arm_pair[0].shoulder],
            positions[arm_pair[1].shoulder],
        );
        if let (Some(l), Some(a)) = (legs_side, arms_side) {
            sides = Some((l, a));
            break;
        }
    }
    let (legs_first_left, arms_first_left) = sides.ok_or(
        "left cannot be told from right: in the rest pose (and the pose given) the thighs or \
         shoulders do not stand apart across the way the feet point",
    )?;
    let order = |first_left: bool| if first_left { [0, 1] } else { [1, 0] };
    Ok(Limbs {
        legs: order(legs_first_left).map(|i| Some(leg_pair[i])),
        arms: order(arms_first_left).map(|i| Some(arm_pair[i])),
        problems: Vec::new(),
    })
}

/// Where the foot below `ankle` points to: its furthest-reaching child, else its End Site;
/// `None` for an ankle that ends the leg with no length beyond.
fn toe_point(
    skeleton: &Skeleton,
    positions: &[Vector3<f64>],
    rotations: &[UnitQuaternion<f64>],
    ankle: usize,
) -> Option<Vector3<f64>> {
    let tree_length = |j: usize| skeleton.offsets()[j].norm();
    if let Some(toe) = skeleton
        .children(ankle)
        .filter(|&c| tree_length(c) > 1e-9)
        .max_by(|&a, &b| tree_length(a).total_cmp(&tree_length(b)))
    {
        return Some(positions[toe]);
    }
    skeleton.end_sites()[ankle]
        .filter(|e| e.norm() > 1e-9)
        .map(|e| positions[ankle] + rotations[ankle] * e)
}

/// The head: the end of the longest chain up from the chest that is not an arm. Where that
/// chain's last joint has nothing beyond it and a bone longer than the one below, it marks
/// the top of the head (Mixamo's `HeadTop_End`), and the head is the joint below it.
pub(super) fn head(skeleton: &Skeleton, chest: usize, upper_arms: &[usize]) -> Option<usize> {
    let tree = Tree::new(skeleton);
    let on_an_arm = |c: usize| upper_arms.iter().any(|&a| tree.is_within(a, c));
    let neck = skeleton
        .children(chest)
        .filter(|&c| !on_an_arm(c))
        .max_by(|&a, &b| tree.branch(a).total_cmp(&tree.branch(b)))?;
    let chain = tree.main_chain(neck);
    let last = *chain.last()?;
    let below = chain.len().checked_sub(2).map(|i| chain[i]);
    match below {
        Some(below) if tree.end[last] <= 0.0 && tree.length[last] > 1.2 * tree.length[below] => {
            Some(below)
        }
        _ => Some(last),
    }
}
