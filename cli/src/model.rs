//! Retargeting with the network: the baseline's normalized clip through the trained model and
//! the kinematic optimizer, then IK of the target body onto the result.

use std::path::Path;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mocap_dataset::filter::{EVAL_CUTOFF_HZ, low_pass};
use mocap_dataset::{Baseline, Grounding, leg_ik, plant_feet_rolling_at, retarget_cleaned_onto};
use mocap_ik::{IkReport, fit_body, fitting_ik};
use mocap_latent_opt::{
    ClipResult, Inputs, LatentInit, ObjectiveWeights, OptimizeOptions, Solver, TrajectoryReference,
    retarget_clip,
};
use mocap_nn::{Checkpoint, Denoiser, FeatureStats, Model};
use mocap_skeleton::nalgebra::{Rotation3, Vector3};
use mocap_skeleton::{
    Body, FEATURE_COUNT, FeatureFrame, JOINT_COUNT, Motion, Positions, VELOCITY_X, VELOCITY_Z,
    YAW_VELOCITY, body_positions, features, joint, positions_from_features, trajectory,
};

use crate::denoise::{DenoiseReport, denoise_positions, load_denoiser};

/// A trained network with the statistics of its data.
#[derive(Debug)]
pub(crate) struct TrainedModel {
    pub(crate) model: Model<f32>,
    pub(crate) stats: FeatureStats,
}

impl TrainedModel {
    pub(crate) fn load(path: &Path) -> anyhow::Result<TrainedModel> {
        let checkpoint = Checkpoint::load_weights(path)
            .with_context(|| format!("reading the model {}", path.display()))?;
        let Some(stats) = checkpoint.stats else {
            bail!(
                "{} has no feature statistics: it was not written by `train`",
                path.display()
            );
        };
        let config = &checkpoint.model.config;
        if config.channels != FEATURE_COUNT || config.ratios != 5 {
            bail!(
                "{} predicts {} values from {} ratios; retargeting needs {FEATURE_COUNT} from 5",
                path.display(),
                config.channels,
                config.ratios
            );
        }
        Ok(TrainedModel {
            model: checkpoint.model,
            stats,
        })
    }
}

/// `--solver`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum SolverChoice {
    /// argmin's L-BFGS, More-Thuente line search (the paper's).
    Lbfgs,
    /// Plain Adam, learning rate 0.01.
    Adam,
    /// argmin's nonlinear conjugate gradient (Polak-Ribière).
    Cg,
    /// argmin's steepest descent.
    SteepestDescent,
}

/// How the model's answer is refined: the optimizer flags shared by `retarget`, `eval`, `demo`.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct OptimizerArgs {
    /// Iterations of the kinematic optimizer per window (0: the network's answer as it is).
    #[arg(long, default_value_t = 100)]
    pub(crate) iterations: u64,
    /// The optimizer's minimizer.
    #[arg(long, value_enum, default_value_t = SolverChoice::Lbfgs)]
    pub(crate) solver: SolverChoice,
    /// Start the latent code from re-encoding the first prediction (the paper's "project
    /// back") instead of from the network's own latent code.
    #[arg(long)]
    pub(crate) project_back: bool,
    /// Hold the root's velocities to the source's (scaled by the legs, as the baseline does),
    /// the feet on the network's own path, instead of holding both to the baseline's path
    /// (the default, with `--root baseline`) or the velocities to the network's first answer
    /// (`--root network`, the paper's).
    #[arg(long)]
    pub(crate) source_trajectory: bool,
    /// Leave the feet as the IK fit puts them. By default the feet the source has in contact
    /// are then held where they land and kept above the floor by the baseline's leg IK (not
    /// in the paper; on Bandai validation clips it takes skating from 22.7 to 3.6 cm/s).
    #[arg(long)]
    pub(crate) no_plant_feet: bool,
    /// Whose path the root travels: `baseline` (the default; not in the paper), the
    /// baseline's answer, the scaled source's, with the pose from the network; or `network`,
    /// the paper's, the optimized answer's own, which drifts from the source's path (on
    /// Bandai validation clips 44 cm from the baseline's joints, against 5.7).
    #[arg(long, value_enum, default_value_t = RootPath::Baseline)]
    pub(crate) root: RootPath,
    /// Which baseline's answer guides the optimizer (its pose, its path, its feet): `auto`
    /// (the default; not in the paper), the baseline on the source as it is where the
    /// source's root carries no more white noise than clean capture, on the source low-passed
    /// (6 Hz, `eval --jitter`'s filtered baseline) where it carries that of noisy capture;
    /// `raw` or `filtered` for either always.
    #[arg(long, value_enum, default_value_t = GuideChoice::Auto)]
    pub(crate) guide: GuideChoice,
    /// Weight of the optimizer's pose term, which holds the answer near the IK baseline's
    /// pose (not in the paper, whose objective has none: 0). On Bandai validation clips the
    /// network's output stood 5.2-6.6 cm from the baseline's joints without it, 2.4-2.7 with
    /// the default, its feet skating a little more (ARCHITECTURE.md).
    #[arg(long, default_value_t = POSE_WEIGHT, value_name = "W")]
    pub(crate) pose_weight: f64,
    /// The pose term's weight where the optimizer is guided by the filtered baseline (a noisy
    /// source, `--guide`; not in the paper): that guide stands nearer the clean motion than
    /// the network's answer does, so it pulls harder (ARCHITECTURE.md).
    #[arg(long, default_value_t = NOISY_POSE_WEIGHT, value_name = "W")]
    pub(crate) noisy_pose_weight: f64,
    /// Weight of the optimizer's foot-contact term (the paper's: 5), which holds the feet
    /// against the pose term's pull.
    #[arg(long, default_value_t = CONTACT_WEIGHT, value_name = "W")]
    pub(crate) contact_weight: f64,
    /// Low-pass (Hz) of the optimized answer's joints before the IK fit, against the
    /// decoder's buzz (not in the paper: 0 leaves it out). On Bandai validation clips it
    /// takes the output's jerk from 170 k to 25 k cm/s³ (the baseline's: 62 k).
    #[arg(long, default_value_t = SMOOTH_HZ, value_name = "HZ")]
    pub(crate) smooth_hz: f64,
    /// Below this frequency (Hz) the output's pose is its guide's, the baseline's answer, above
    /// it the network's (not in the paper: 0 leaves the whole pose to the network; a noisy
    /// source's is `--noisy-posture-hz`). The network's answer stands furthest from the
    /// baseline in its slow posture, most on rigs unlike its training data: on CMU clips 9.1
    /// cm with the whole pose, 1.6 at 2 Hz, 0.23 with this default, under a 6 Hz filter's blur
    /// (ARCHITECTURE.md).
    #[arg(long, default_value_t = POSTURE_HZ, value_name = "HZ")]
    pub(crate) posture_hz: f64,
    /// The same cutoff where the guide is the filtered baseline (a noisy source, `--guide`;
    /// not in the paper). By default twice the filter's: on noisy capture the network's
    /// answer, above the filter's cutoff too, stood further from the clean motion than the
    /// filtered guide's, so the output's pose is the guide's nearly whole (ARCHITECTURE.md).
    #[arg(long, default_value_t = NOISY_POSTURE_HZ, value_name = "HZ")]
    pub(crate) noisy_posture_hz: f64,
    /// A denoiser (`train-denoiser`; not in the paper): where the source is noisy (as
    /// `--guide` decides) the guide is the baseline on the normalized source cleaned by it,
    /// instead of on the source low-passed. `retarget` without a model cleans every source
    /// with it; `eval` adds the `denoised` row.
    #[arg(long, value_name = "DENOISER")]
    pub(crate) denoiser: Option<std::path::PathBuf>,
    /// The denoiser `--denoiser` names, once [`OptimizerArgs::load_denoiser`] has read it.
    #[arg(skip)]
    pub(crate) loaded_denoiser: Option<std::sync::Arc<Denoiser<f32>>>,
}

/// A low-pass flag's value: 0 (off) or a cutoff under 30 Hz, half of 60 fps, the rate every
/// filter of the pipeline runs at.
pub(crate) fn check_cutoff(flag: &str, hz: f64) -> anyhow::Result<()> {
    if !(0.0..30.0).contains(&hz) {
        bail!("{flag} must be 0 (off) or a cutoff under 30 Hz (half of 60 fps); got {hz}");
    }
    Ok(())
}

/// The default `--pose-weight`, with [`CONTACT_WEIGHT`] chosen in session 12 on clips never
/// trained on (30 Bandai validation clips, 13 CMU clips, 24 held-out Bandai runs; session
/// 10's hour model; arms 0.8 / legs 1.3, arms 1.3 / legs 0.8, spine 1.5; with the feet held
/// on the baseline's path, `TrajectoryReference::Guide`). Without the term the joints stood
/// 5.2-6.6 cm from the baseline's on Bandai (16 on CMU, 11 on the runs), the network's
/// reconstruction error; with it 2.4-2.7 (9.0, 6.5). Its price is skating: pose 0 with
/// contacts 50 skated 1.09-1.13 times the baseline's on Bandai, 0.82 on CMU; this pair
/// 1.16-1.26, 1.04. Pose 1 with contacts 50, 2 with 100 and 5 with 500 lie on the same front.
pub(crate) const POSE_WEIGHT: f64 = 3.0;

/// The default `--noisy-pose-weight`: the pose weight where the guide is the baseline on the
/// low-passed source ([`guide_positions`]), blended with [`POSE_WEIGHT`] as the guide is.
/// Measured in session 14 (the hour's model; with 1 cm of jitter, the three bodies; distance
/// to the clean baseline in cm, skating in cm/s): 30 Bandai validation clips 3: 2.75, 2.75,
/// 2.68; 10: 2.44, 2.41, 2.35; 30: 2.30, 2.26, 2.21, skating 3.09-3.15 against the filter's
/// 4.30 on the first body at all three. On 13 CMU clips 9.24, 8.76, 9.94 -> 8.43, 8.04, 9.16
/// (10) -> 8.04, 7.72, 8.78 (30), skating 4.90, 3.40, 4.04 -> 5.49, 3.88, 4.60 -> 6.01,
/// 4.27, 5.05, the filter's 5.77, 3.73, 4.68: 30 skates more than the filter there, 10 on one
/// body by 4 % (the feet's roll followed at 1.5 Hz; at [`NETWORK_PITCH_FOLLOW_HZ`]'s 1 Hz, 10
/// skates 5.24, 3.70, 4.39, under the filter on all three).
pub(crate) const NOISY_POSE_WEIGHT: f64 = 10.0;

/// The default `--contact-weight` (the paper's 5): with the pose term the feet are held by
/// this term against the pull of the baseline's pose; at 5 with pose 3 the Bandai bodies
/// skated up to 1.42 times the baseline's ([`POSE_WEIGHT`]).
pub(crate) const CONTACT_WEIGHT: f64 = 200.0;

/// The default `--smooth-hz`. The decoder's answer carries power the motion does not, from
/// 5 Hz up (10 to 35 times the baseline's above 9 Hz on 30 Bandai validation clips): its jerk
/// was 5 times the baseline's. Low-passed at 8 Hz, the output's jerk fell from 170 to 25 k
/// cm/s³ (the baseline's 62) with the distance to the baseline within 0.02 cm and skating as
/// before; at 12 Hz 39 k, at 4 Hz 20 k with more skating; with the pose term 12 Hz left the
/// decoder's 6-12 Hz wavering in the hands (CMU: 96 k against 49 k at 8 Hz).
pub(crate) const SMOOTH_HZ: f64 = 8.0;

/// The default `--posture-hz`: the output's pose is its guide's, the baseline's answer, under
/// 12 Hz, as a noisy source's is ([`NOISY_POSTURE_HZ`]), and of the network's answer, already
/// low-passed at [`SMOOTH_HZ`], little passes above it. The bound for clean capture is
/// the output nearer the baseline than the filter's blur (the baseline on the source
/// low-passed at 6 Hz), and the network's motion above any lower cutoff stood further from
/// the baseline than that. Measured in session 22 (session 21's hour model, arms 0.8 / legs
/// 1.3, clean clips never trained on; Bandai validation / runs / CMU; distance to the
/// baseline in cm, skating in cm/s; the feet's roll at 2 Hz, [`GUIDE_PITCH_FOLLOW_HZ`]):
/// 12 Hz 0.107 / 0.224 / 0.234, skating 2.06 / 7.06 / 3.39 (the baseline's 2.52 / 8.02 /
/// 4.70), jerk 29 / 85 / 50 k cm/s³ (59 / 238 / 80); the filter's blur 0.147 / 0.552 / 0.374.
/// With the roll at 4 Hz: 6 Hz 0.166 / 0.561 / 0.412, 12 Hz 0.078 / 0.218 / 0.203, 20 Hz 0.062
/// / 0.168 / 0.164. Session 16's 2 Hz (the lowest cutoff at which every set stood under the
/// issue's 3 cm; the network kept the steps' and swings' fast shape) left the output 0.676 /
/// 2.313 / 1.622 cm from the baseline, smoother than the capture (jerk 34 / 102 / 58 k) and
/// further from it than the filter: `--posture-hz 2` still gives it (ARCHITECTURE.md).
pub(crate) const POSTURE_HZ: f64 = 12.0;

/// The default `--noisy-posture-hz`, twice the filtered baseline's cutoff: on a noisy source
/// the output's pose is, in effect, its filtered guide's, low-passed once more at 12 Hz; of
/// the network's answer, already low-passed at [`SMOOTH_HZ`], little passes above it. The
/// network's part does not earn more. With 1 cm of jitter, from the clean baseline (session
/// 17, first body, Bandai validation / runs / CMU, cm): 6 Hz 0.69 / 1.09 / 0.85, 8 Hz 0.68 /
/// 0.98 / 0.78, 12 Hz 0.67 / 0.92 / 0.75, 29 Hz 0.68 / 0.92 / 0.74 (`guide-only` 0.68 /
/// 0.92 / 0.74); skating 2.24 / 7.71 / 3.72 cm/s at 6 Hz, 2.18 / 7.46 / 3.52 at 12, 2.29 /
/// 8.08 / 3.69 at 29; jerk 21 / 59 / 38 k cm/s³ at 6 Hz, 20 / 48 / 30 at 12; the path 0.145 /
/// 0.246 / 0.140 cm a frame off the clean source's at 6 Hz, 0.159 / 0.254 / 0.147 at 12 (the
/// filter's 0.163 / 0.262 / 0.149). Session 16 had chosen 6 Hz, the filter's cutoff, from
/// lower cutoffs, every one further from the clean motion (1.45, 1.21, 0.95, 0.85 cm at 1, 2,
/// 4, 6 Hz on Bandai), expecting the network to restore what the filter takes away; measured,
/// its answer above 6 Hz stands further from the clean motion than nothing does.
pub(crate) const NOISY_POSTURE_HZ: f64 = 12.0;

/// Whose path the network's output root travels (`--root`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum RootPath {
    /// The baseline's: the scaled source's path.
    Baseline,
    /// The network's optimized answer's (the paper).
    Network,
}

/// Which baseline's answer guides the optimizer (`--guide`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum GuideChoice {
    /// The baseline on the source as it is where the source is clean, on the source
    /// low-passed where it is noisy, by the white noise estimated on the baseline's hips.
    Auto,
    /// The baseline on the source as it is.
    Raw,
    /// The baseline on the source low-passed at 6 Hz.
    Filtered,
}

impl GuideChoice {
    /// How much of the guide (0 to 1) is the baseline on the source as it is, given how clean
    /// the source is ([`source_fast_share`]).
    fn raw_share(self, clean_share: f64) -> f64 {
        match self {
            GuideChoice::Raw => 1.0,
            GuideChoice::Filtered => 0.0,
            GuideChoice::Auto => clean_share,
        }
    }
}

impl OptimizerArgs {
    /// Reads the denoiser `--denoiser` names, if any (once, before the clips).
    pub(crate) fn load_denoiser(&mut self) -> anyhow::Result<()> {
        if let Some(path) = &self.denoiser {
            self.loaded_denoiser = Some(std::sync::Arc::new(load_denoiser(path)?));
        }
        Ok(())
    }

    /// An error naming the flag whose value cannot be used.
    fn check(&self) -> anyhow::Result<()> {
        for (flag, weight) in [
            ("--pose-weight", self.pose_weight),
            ("--noisy-pose-weight", self.noisy_pose_weight),
            ("--contact-weight", self.contact_weight),
        ] {
            if !(weight >= 0.0 && weight.is_finite()) {
                bail!("{flag} must be a weight of 0 or more; got {weight}");
            }
        }
        for (flag, cutoff) in [
            ("--smooth-hz", self.smooth_hz),
            ("--posture-hz", self.posture_hz),
            ("--noisy-posture-hz", self.noisy_posture_hz),
        ] {
            check_cutoff(flag, cutoff)?;
        }
        Ok(())
    }

    /// The posture's cutoff (Hz, 0 for none) for a guide of which `raw_share` (0 to 1) is the
    /// baseline on the source as it is: `--posture-hz` and `--noisy-posture-hz` blended as the
    /// guide blends the two baselines (0, the network's own posture, where either is 0).
    fn posture_hz(&self, raw_share: f64) -> f64 {
        let (clean, noisy) = (self.posture_hz, self.noisy_posture_hz);
        match raw_share {
            share if share >= 1.0 => clean,
            share if share <= 0.0 => noisy,
            _ if clean == 0.0 || noisy == 0.0 => 0.0,
            share => share * clean + (1.0 - share) * noisy,
        }
    }

    /// How fast (Hz) a held foot of the output follows its motion's roll, for a guide of which
    /// `raw_share` (0 to 1) is the baseline on the source as it is: where a side's posture
    /// cutoff (`--posture-hz`, `--noisy-posture-hz`) leaves the network its posture (0, or
    /// under [`GUIDE_FEET_POSTURE_HZ`]), its feet pitch to and fro and the roll is followed at
    /// [`NETWORK_PITCH_FOLLOW_HZ`], else at [`GUIDE_PITCH_FOLLOW_HZ`]; the two sides blended
    /// as the guide blends the two baselines.
    fn pitch_follow_hz(&self, raw_share: f64) -> f64 {
        let side = |cutoff: f64| {
            // 0 (the network's whole posture) is under it too.
            if cutoff < GUIDE_FEET_POSTURE_HZ {
                NETWORK_PITCH_FOLLOW_HZ
            } else {
                GUIDE_PITCH_FOLLOW_HZ
            }
        };
        let share = raw_share.clamp(0.0, 1.0);
        share * side(self.posture_hz) + (1.0 - share) * side(self.noisy_posture_hz)
    }

    /// The optimizer's options for a guide of which `raw_share` (0 to 1, [`guide_positions`])
    /// is the baseline on the source as it is: the pose weight blends `--pose-weight` and
    /// `--noisy-pose-weight` as the guide blends the two baselines.
    fn options(&self, raw_share: f64) -> OptimizeOptions {
        OptimizeOptions {
            solver: match self.solver {
                SolverChoice::Lbfgs => Solver::Lbfgs { memory: 10 },
                SolverChoice::Adam => Solver::Adam {
                    learning_rate: 0.01,
                },
                SolverChoice::Cg => Solver::ConjugateGradient,
                SolverChoice::SteepestDescent => Solver::SteepestDescent,
            },
            max_iterations: self.iterations,
            weights: ObjectiveWeights {
                pose: raw_share * self.pose_weight + (1.0 - raw_share) * self.noisy_pose_weight,
                contacts: self.contact_weight,
                ..ObjectiveWeights::default()
            },
            init: if self.project_back {
                LatentInit::ProjectBack
            } else {
                LatentInit::Forward
            },
            trajectory: if self.source_trajectory {
                TrajectoryReference::Source
            } else if self.root == RootPath::Baseline {
                // The baseline's path is the one the answer will travel (`with_path_of`).
                TrajectoryReference::Guide
            } else {
                TrajectoryReference::Prediction
            },
            ..OptimizeOptions::default()
        }
    }
}

/// `--model` and the optimizer's flags, as `retarget` and `eval` take them.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct NetworkArgs {
    /// A trained network (`train`'s checkpoint): use it and the kinematic optimizer beside or
    /// instead of the IK baseline.
    #[arg(long, value_name = "CHECKPOINT")]
    pub(crate) model: Option<std::path::PathBuf>,
    #[command(flatten)]
    pub(crate) optimizer: OptimizerArgs,
}

impl NetworkArgs {
    /// The network, when one is named.
    pub(crate) fn load(&self) -> anyhow::Result<Option<TrainedModel>> {
        self.model.as_deref().map(TrainedModel::load).transpose()
    }
}

/// The network's retargeting of one clip.
#[derive(Debug)]
pub(crate) struct ModelRetarget {
    /// The target body's motion (its skeleton, 60 fps), fitted to the optimized positions.
    pub(crate) motion: Motion,
    /// Its canonical joint positions.
    pub(crate) positions: Vec<Positions>,
    /// The network's first answer, as positions placed like the result (not fitted).
    pub(crate) first_positions: Vec<Positions>,
    /// The optimized features (low-passed by `--smooth-hz`; their own posture, not yet the
    /// guide's), placed as world positions where the output's root goes (before the IK fit).
    pub(crate) optimized_positions: Vec<Positions>,
    /// The optimizer's windows.
    pub(crate) windows: ClipResult,
    /// The IK fit of every frame.
    pub(crate) fit: Vec<IkReport>,
    /// The baseline's answer that guided it, and the feet it held: what
    /// [`ModelRetarget::guide_only`] runs the same steps on.
    guide: Guide,
    contacts: Vec<[bool; 4]>,
}

impl ModelRetarget {
    /// The output's steps with the network left out, on this result's guide and contacts
    /// ([`guide_only_positions`]), `optimizer` the flags the result was made with.
    pub(crate) fn guide_only(&self, body: &Body, optimizer: &OptimizerArgs) -> Vec<Positions> {
        guide_only_positions(&self.guide, &self.contacts, body, optimizer)
    }

    /// [`refined_baseline`] on this result's guide and contacts: the same positions, without
    /// building the guide again (for a noisy source, a second retarget of the low-passed
    /// clip).
    pub(crate) fn refined(
        &self,
        body: &Body,
        optimizer: &OptimizerArgs,
        refine_hz: f64,
    ) -> Vec<Positions> {
        body_positions(&guide_refitted(
            &self.guide,
            &self.contacts,
            body,
            optimizer,
            refine_hz,
        ))
    }
}

/// `frames` with the root's velocity and turning of `path` (frame by frame; frames past its
/// end keep their own), and every joint moved by the low-passed ([`HIPS_PATH_CUTOFF_HZ`])
/// difference between `path`'s Hips and theirs, across the floor and, by
/// [`RISE_WITH_HIPS`], up and down: the pose of one motion on the path of another, the Hips
/// following the other's but for its fastest wavering. Where the source carries no more
/// noise than clean capture does ([`FAST_HIPS_NOISE_CM`]), the difference across the floor is
/// taken whole, fastest part too: the Hips then travel exactly the path's.
///
/// The reference point's path alone left the network's Hips wavering about it: on 30 Bandai
/// validation clips (never trained on; arms 0.8 / legs 1.3) the output's root velocity was
/// 0.064 cm a frame off the source's. With the Hips moved onto the baseline's outright and
/// weighted [`HIPS_FIT_WEIGHT`] in the fit, 0.0065, but then the baseline's Hips brought a
/// noisy source's noise with them (1 cm of jitter: 2.6 cm a frame off, jerk nine times the
/// network's). With the difference low-passed: 0.039 on the clean clips; with jitter 0.33
/// against 0.175 before (the filtered baseline's: 0.34), at 3 to 5% more jerk. Moved across
/// the floor alone, the joints stood as far from the baseline's as before (5.94 cm; with
/// jitter 6.08 cm from the clean baseline's, 6.03 before); the rise ([`RISE_WITH_HIPS`])
/// brought them nearer.
///
/// `fast_share` (0 to 1) is how much of the difference's fastest part is taken: the source's
/// cleanness by [`source_fast_share`], 1 for a clean capture.
fn with_path_of(
    frames: &[FeatureFrame],
    path: &[FeatureFrame],
    fast_share: f64,
) -> Vec<FeatureFrame> {
    let hips = 3 * (1 + joint::HIPS);
    let shared = frames.len().min(path.len());
    // The Hips' move per frame, x, y and z in the reference point's facing frame: the
    // difference's slow part, and across the floor its fast part by `fast_share`.
    let [dx, dy, dz] = [0, 1, 2].map(|axis| {
        let raw: Vec<f64> = (0..shared)
            .map(|t| path[t][hips + axis] - frames[t][hips + axis])
            .collect();
        let slow = mocap_dataset::filter::low_pass_signal(&raw, HIPS_PATH_CUTOFF_HZ, 60.0);
        let share = if axis == 1 { 0.0 } else { fast_share };
        raw.iter()
            .zip(slow)
            .map(|(r, s)| s + share * (r - s))
            .collect::<Vec<f64>>()
    });
    frames
        .iter()
        .enumerate()
        .map(|(t, frame)| {
            let mut out = *frame;
            if let Some(p) = path.get(t) {
                for k in [VELOCITY_X, VELOCITY_Z, YAW_VELOCITY] {
                    out[k] = p[k];
                }
                for point in 1..=JOINT_COUNT {
                    out[3 * point] += dx[t];
                    out[3 * point + 2] += dz[t];
                    out[3 * point + 1] += RISE_WITH_HIPS[point - 1] * dy[t];
                }
            }
            out
        })
        .collect()
}

/// The white noise (cm, [`white_noise_deviation`]) on the Hips of `frames` across the floor,
/// x and z pooled: what tells a noisy capture from a clean one ([`FAST_HIPS_NOISE_CM`]).
///
/// [`white_noise_deviation`]: mocap_dataset::filter::white_noise_deviation
fn hips_noise(frames: &[FeatureFrame]) -> f64 {
    let hips = 3 * (1 + joint::HIPS);
    let deviation = |axis: usize| {
        let signal: Vec<f64> = frames.iter().map(|f| f[hips + axis]).collect();
        mocap_dataset::filter::white_noise_deviation(&signal, 60.0)
    };
    (0.5 * (deviation(0).powi(2) + deviation(2).powi(2))).sqrt()
}

/// The baseline's answer that guides the optimizer (`--guide`): with `auto`, the baseline on
/// the source as it is where the white noise on the source's Hips ([`source_fast_share`]) is
/// what clean capture carries, the baseline on the source low-passed at `EVAL_CUTOFF_HZ` where it is
/// what noisy capture carries, and between [`FAST_HIPS_NOISE_CM`]'s two values a blend by
/// [`fast_hips_share`]: the same rule that decides how much of the Hips' fast motion the
/// output takes. The guide's path is the one the output's root travels ([`with_path_of`]),
/// its pose what the pose term pulls towards and its feet where the contacts hold them: a
/// noisy guide put the noise back into the answer. Measured in session 14 (the hour's model,
/// 1 cm of jitter, 30 Bandai validation clips, three bodies): 3.12, 2.91, 2.92 -> 2.75, 2.75,
/// 2.68 cm from the clean baseline, all of it from the root's path (with the path from the
/// raw baseline instead, 3.12 on the first body again). Until session 17 the filtered guide
/// was the normalized clip low-passed and retargeted again, not the source low-passed, and
/// stood further from the clean motion than `eval`'s filtered baseline.
///
/// `clean_share` is the source's cleanness ([`source_fast_share`]), which `auto` follows.
/// The cleaned baseline is `cleaned` where the caller has it already
/// ([`cleaned_baseline`] with the same `denoiser`), else made here.
/// Returns the guide and how much of it (0 to 1) is the baseline on the source as it is.
fn guide_positions(
    baseline: &Baseline,
    body: &Body,
    choice: GuideChoice,
    clean_share: f64,
    denoiser: Option<&Denoiser<f32>>,
    cleaned: Option<&Baseline>,
) -> anyhow::Result<(Vec<Positions>, f64)> {
    let raw = &baseline.retargeted.positions;
    let raw_share = choice.raw_share(clean_share);
    if raw_share >= 1.0 {
        return Ok((raw.clone(), 1.0));
    }
    let made;
    let filtered = match cleaned {
        Some(cleaned) => &cleaned.retargeted.positions,
        None => {
            made = cleaned_baseline(baseline, body, denoiser)?;
            &made.retargeted.positions
        }
    };
    let blend = raw
        .iter()
        .zip(filtered)
        .map(|(r, f)| std::array::from_fn(|j| f[j] + raw_share * (r[j] - f[j])))
        .collect();
    Ok((blend, raw_share))
}

/// The baseline on the source of `baseline` cleaned: by `denoiser` where one is given (the
/// normalized source, the frame it was trained in: `eval`'s `denoised` row), else low-passed
/// at `EVAL_CUTOFF_HZ` (the source itself, as `eval`'s filtered baseline is: low-passing the
/// normalized clip instead kept the noise the normalizing fit had turned into the pose).
pub(crate) fn cleaned_baseline(
    baseline: &Baseline,
    body: &Body,
    denoiser: Option<&Denoiser<f32>>,
) -> anyhow::Result<Baseline> {
    match denoiser {
        Some(denoiser) => Ok(denoised_baseline(baseline, body, denoiser)?.0),
        None => Ok(filtered_baseline(baseline, body, EVAL_CUTOFF_HZ)?),
    }
}

/// The baseline on the source of `baseline` low-passed at `cutoff_hz` (`eval`'s filtered
/// row), grounded on the floor read on the source before the low-pass: the low-passed feet
/// keep the noise's slow part, whose lowest dip would sink the floor (ARCHITECTURE.md,
/// mocap-dataset).
pub(crate) fn filtered_baseline(
    baseline: &Baseline,
    body: &Body,
    cutoff_hz: f64,
) -> Result<Baseline, mocap_dataset::DatasetError> {
    retarget_cleaned_onto(
        &low_pass(&baseline.source, cutoff_hz, 60.0),
        baseline.normalized.grounding(),
        body,
    )
}

/// The baseline on the normalized source of `baseline` cleaned by `denoiser`
/// ([`cleaned_baseline`]'s), and what the denoiser did.
pub(crate) fn denoised_baseline(
    baseline: &Baseline,
    body: &Body,
    denoiser: &Denoiser<f32>,
) -> anyhow::Result<(Baseline, DenoiseReport)> {
    let (cleaned, report) = denoise_positions(&baseline.normalized.positions, denoiser)?;
    // The cleaned clip is the normalized one, on the reference body with its floor at y = 0:
    // read again on the cleaned clip, the floor would sink with the noise the denoiser leaves
    // and alpha rise with the bones its smoothing shortens.
    Ok((
        retarget_cleaned_onto(&cleaned, Grounding::ON_REFERENCE, body)?,
        report,
    ))
}

/// How clean the source of `baseline` is, 0 to 1 ([`fast_hips_share`]), by the white noise
/// on its Hips ([`hips_noise`]) as normalized, on the reference body: a property of the
/// capture, the same whatever body it is retargeted to. (Measured on the target body, as
/// until session 16, the root's scaling by the legs' ratio scaled the noise with it: a clean
/// Bandai run read 0.091 cm on legs 1.3 and 0.056 on legs 0.8, and on the long legs its
/// guide was 78 % the filtered baseline.)
///
/// Since session 20 also by the Hips' motion between [`HIPS_BAND_HZ`] ([`hips_band`]), where
/// noise smoothed on the way shows that the white estimate does not see: the lower of the two
/// shares ([`band_share`]).
fn source_fast_share(baseline: &Baseline) -> f64 {
    fast_hips_share(source_hips_noise(baseline)).min(band_share(source_hips_band(baseline)))
}

/// The RMS (cm, x and z pooled) of the Hips' motion across the floor between
/// [`HIPS_BAND_HZ`]'s two cutoffs, on the normalized source in the features' frame, a sixth
/// of a second at each end left out (where the filters start from a standstill).
fn source_hips_band(baseline: &Baseline) -> f64 {
    let frames = features(&baseline.normalized.positions);
    let hips = 3 * (1 + joint::HIPS);
    let edge = 10;
    if frames.len() <= 2 * edge {
        return 0.0;
    }
    let band = |axis: usize| -> f64 {
        let signal: Vec<f64> = frames.iter().map(|f| f[hips + axis]).collect();
        let [low, high] =
            HIPS_BAND_HZ.map(|hz| mocap_dataset::filter::low_pass_signal(&signal, hz, 60.0));
        let middle = edge..signal.len() - edge;
        let power: f64 = middle.clone().map(|t| (high[t] - low[t]).powi(2)).sum();
        power / middle.len() as f64
    };
    (0.5 * (band(0) + band(2))).sqrt()
}

/// How clean (0 to 1) the source is by [`source_hips_band`]: clean below
/// [`HIPS_BAND_NOISE_CM`]'s first value, noisy above its second, linearly between.
fn band_share(band: f64) -> f64 {
    let [clean, noisy] = HIPS_BAND_NOISE_CM;
    ((noisy - band) / (noisy - clean)).clamp(0.0, 1.0)
}

/// The band (Hz at 60 fps) of the Hips' motion that tells noise smoothed on the way from
/// clean capture ([`source_hips_band`]): above most of the motion and below where such noise
/// was cut.
const HIPS_BAND_HZ: [f64; 2] = [8.0, 15.0];

/// The Hips' motion in [`HIPS_BAND_HZ`] (cm) under which a source is clean by the band and
/// over which it is noisy ([`band_share`]). Measured in session 20 on the clips of
/// ARCHITECTURE.md (arms 0.8 / legs 1.3; the reference body's frame): clean capture 0.001 to
/// 0.027 cm (30 Bandai validation clips), 0.013 to 0.044 (24 runs), 0.007 to 0.050 (13 CMU);
/// 1 cm of jitter low-passed at 15 Hz 0.168 to 0.279, at 8 Hz 0.075 to 0.138; 0.3 cm at 15 Hz
/// 0.051 to 0.094; white jitter of 1 cm 0.148 to 0.234 and of 0.3 cm 0.044 to 0.082, which
/// the white estimate calls noisy already.
const HIPS_BAND_NOISE_CM: [f64; 2] = [0.055, 0.085];

/// The white noise (cm) on the Hips of the source of `baseline` as normalized onto the
/// reference body ([`hips_noise`]).
fn source_hips_noise(baseline: &Baseline) -> f64 {
    hips_noise(&features(&baseline.normalized.positions))
}

/// How much (0 to 1) of the path's fastest Hips motion across the floor (above
/// [`HIPS_PATH_CUTOFF_HZ`]) [`with_path_of`] takes, given the white noise estimated on them
/// (`noise`, cm, `white_noise_deviation`): all of it below [`FAST_HIPS_NOISE_CM`]'s first
/// value, none above its second, linearly between.
fn fast_hips_share(noise: f64) -> f64 {
    let [all, none] = FAST_HIPS_NOISE_CM;
    ((none - noise) / (none - all)).clamp(0.0, 1.0)
}

/// The noise (cm, on the normalized source's Hips in the features' frame: the reference
/// body's, [`source_fast_share`]) below which [`with_path_of`] takes the path's fastest Hips
/// motion across the floor whole and the guide is the baseline on the source as it is, and
/// above which it takes none of it and the guide is the filtered baseline: a clean source's
/// root is followed as the baseline follows it (the root motion a game drives its character
/// with), a noisy one's is low-passed. Measured in session 16 on the clips never trained on
/// of ARCHITECTURE.md: clean sources carry 0.001 to 0.044 cm (30 Bandai validation clips),
/// 0.000 to 0.075 (13 CMU), 0.028 to 0.071 (24 held-out runs); with 0.1 cm of jitter 0.041
/// to 0.203, with 0.3 cm 0.124 to 0.667. These thresholds take every clean clip whole and
/// none of 0.3 cm of jitter; 0.1 cm of jitter, as small as clean capture's own, falls
/// either side. Session 13 chose 0.06 and 0.1 cm on the baseline retargeted to legs 1.3
/// (0.046 and 0.077 on the reference body), where they took part of the active runs for
/// noisy (ARCHITECTURE.md).
const FAST_HIPS_NOISE_CM: [f64; 2] = [0.08, 0.12];

/// How much of the Hips' rise or fall [`with_path_of`] gives each canonical joint: all above
/// the legs, half at the knees, none at the feet, which stay where the network put them (the
/// planting holds them on the floor); the fit then bends the legs. On the 30 Bandai clips
/// there (arms 0.8 / legs 1.3) the distance to the baseline fell from 5.94 to 5.54 cm and
/// skating from 4.11 to 3.68 cm/s; on 24 held-out runs 13.1 -> 11.3 cm; on 13 CMU clips 19.6 ->
/// 16.5 cm, with skating 4.8 -> 5.3 (the baseline's 4.3). The knees wholly or not at all:
/// within 0.04 cm of that.
const RISE_WITH_HIPS: [f64; JOINT_COUNT] = {
    let mut share = [1.0; JOINT_COUNT];
    let mut side = 0;
    while side < 2 {
        let [_, knee, foot, toe] = joint::LEGS[side];
        share[knee] = 0.5;
        share[foot] = 0.0;
        share[toe] = 0.0;
        side += 1;
    }
    share
};

/// The low-pass (Hz at 60 fps) of how far [`with_path_of`] moves the network's Hips onto the
/// baseline's: the eval's filter's cutoff. On the 30 clips there, root velocity 0.039 / 0.33
/// cm a frame off the clean source's (clean / 1 cm of jitter); 3 Hz: 0.048 / 0.20; 10 Hz:
/// 0.034 / 0.61 with a fifth more jerk on the jittered clips. (Measured before the fast part
/// came back whole on clean sources: [`FAST_HIPS_NOISE_CM`].)
const HIPS_PATH_CUTOFF_HZ: f64 = 6.0;

/// The weight of the Hips, against 1 for every other joint, in the IK fit of the target body
/// to the network's positions when the root travels the baseline's path: the fit then keeps
/// the Hips on it (measured with the Hips moved onto the baseline's outright, on the 30 clips
/// of [`with_path_of`]: root velocity 0.0065 cm a frame off the source's; weight 1: 0.016 on
/// its 18 standing clips and 0.038 on its 12 walks, 100: 0.0006 and 0.001, with 2% more jerk
/// than 10).
const HIPS_FIT_WEIGHT: f64 = 10.0;

/// The low-pass (Hz at 60 fps) of the heel-to-toe extent that a foot of the network's output
/// held at heel and toe follows when it is planted, where the output keeps the network's
/// posture (a posture cutoff under [`GUIDE_FEET_POSTURE_HZ`]): lower than the baseline's
/// (`PLANT_PITCH_FOLLOW_HZ`, 4 Hz), because the network's feet pitch to and fro while they
/// stand and the planting's following of that was the whole of the output's extra skating
/// (session 13, 30 Bandai validation clips never trained on, arms 0.8 / legs 1.3: heel and
/// toe held both slid 1.67 cm/s against each other along the foot, the baseline's 1.07;
/// translation and turn were the baseline's or less). Measured on the three bodies of
/// ARCHITECTURE.md (output skating over the baseline's; Bandai validation / 13 CMU clips /
/// 24 held-out runs): 4 Hz 1.16-1.26 / 1.04-1.17 / 0.74-0.88; 3 Hz 1.12-1.20 / 1.01-1.12;
/// 2 Hz 1.04-1.09 / 0.95-1.05; 1.5 Hz 0.98-1.03 / 0.90-0.99 / 0.58-0.71; 1 Hz 0.89-0.92 /
/// 0.84-0.93, the distance to the baseline within 0.02 cm and jerk 5 % (1.5 Hz) to 9 % (1 Hz)
/// above 4 Hz's (session 10's run of the hour's command). Session 14's run of the same
/// command, with session 14's noisy guide: 1.5 Hz 1.00-1.09 / 0.91-0.98 / 0.60-0.73, 1 Hz
/// 0.92-0.99 / 0.86-0.93 / 0.55-0.70, the distance within 0.02 cm and the jerk within 1 k
/// cm/s³; with 1 cm of jitter 1 Hz skates under the filtered baseline on CMU too (0.91-0.99
/// times its, 1.5 Hz 0.95-1.04). Two runs of one recipe left 1.5 Hz from 3 % under the
/// bound to 1 % under it; 1 Hz keeps a margin on both. A held foot's real roll still ends
/// where the motion's does (`plant.rs`'s tests).
const NETWORK_PITCH_FOLLOW_HZ: f64 = 1.0;

/// The same where the output's posture is its guide's ([`OptimizerArgs::pitch_follow_hz`]):
/// the feet then pitch as the guide's do, not to and fro as the network's, and a roll this
/// slow only bends the knees and sinks the hips away from the baseline's. Measured with the
/// denoised guide in session 18 (1 cm of jitter, 30 Bandai validation clips, arms 0.8 / legs
/// 1.3, session 14's hour model; from the clean baseline): 1 Hz 0.653 cm, skating 2.10 cm/s;
/// 2 Hz 0.610, 2.55; 4 Hz 0.603, 2.98 (the filtered baseline 0.618, 4.02). In session 22 on
/// clean clips with the posture the guide's under 12 Hz (the same body, Bandai validation /
/// runs / CMU; from the baseline): 1 Hz 0.185 / 0.261 / 0.292 cm, skating 1.69 / 5.25 /
/// 3.13; 2 Hz 0.107 / 0.224 / 0.234, 2.06 / 7.06 / 3.39; 4 Hz 0.078 / 0.218 / 0.203, 2.33 /
/// 7.94 / 3.72 (the baseline's skating 2.52 / 8.02 / 4.70). 2 Hz keeps most of the
/// distance's fall with the feet at 0.72 to 0.88 times the baseline's skating.
const GUIDE_PITCH_FOLLOW_HZ: f64 = 2.0;

/// The posture cutoff (Hz) from which the output's feet are its guide's rather than the
/// network's ([`OptimizerArgs::pitch_follow_hz`]). Measured in session 22 with the roll at 4
/// Hz (clean, the bodies and clips of [`GUIDE_PITCH_FOLLOW_HZ`]; skating over the
/// baseline's): posture 2 Hz 1.13 / 1.09 / 1.01, 6 Hz 0.98 / 1.04 / 0.87, 12 Hz 0.92 / 0.99
/// / 0.79; at 2 Hz the roll at 1 Hz kept it at 0.83 / 0.79 / 0.83.
const GUIDE_FEET_POSTURE_HZ: f64 = 6.0;

/// The low-pass (Hz at 60 fps) of the source whose feet the network's path holds in contact
/// (not in the paper, which takes the source's as they are). On 30 Bandai validation clips
/// with 1 cm of jitter it took the output's skating from 22.3 to 4.1 cm/s (the baseline on
/// that noise: 70); on the clean clips from 3.6 to 4.1, contacts measured as the clean source
/// has them (6 Hz: 4.2 and 4.1; 15 Hz: 4.7 and 3.9).
const CONTACT_CUTOFF_HZ: f64 = 10.0;

/// `low_passed` contacts (each foot point's flags, frame by frame), each run of contact grown
/// at either end through the frames where `raw` has that point in contact too: a step starts
/// and ends where the source's own contacts say, while the raw flags' flicker between steps
/// (capture noise) stays out. Where the low-passed flags started a step later or ended it
/// sooner than the raw ones, the feet had been free on frames the source has them down.
/// Measured in session 11 on clips never trained on (arms 0.8 / legs 1.3, output
/// skating in cm/s): 30 Bandai validation clips 3.93 -> 3.38 (the baseline 2.80), with 1 cm
/// of jitter 4.27 -> 4.01; 24 held-out runs 30.6 -> 21.2; 13 CMU clips 5.90 -> 5.39, with
/// jitter 6.83 -> 6.21; the distance to the baseline within 0.04 cm of before.
fn grown_contacts(low_passed: &[[bool; 4]], raw: &[[bool; 4]]) -> Vec<[bool; 4]> {
    let mut grown = low_passed.to_vec();
    let frames = low_passed.len().min(raw.len());
    for point in 0..4 {
        for t in 0..frames {
            if !low_passed[t][point] {
                continue;
            }
            // Back from a run's first frame, forward from its last, while raw agrees.
            if t == 0 || !low_passed[t - 1][point] {
                for u in (0..t).rev().take_while(|&u| raw[u][point]) {
                    grown[u][point] = true;
                }
            }
            if t + 1 == frames || !low_passed[t + 1][point] {
                for u in (t + 1..frames).take_while(|&u| raw[u][point]) {
                    grown[u][point] = true;
                }
            }
        }
    }
    grown
}

/// `frames` with every joint's coordinates (relative to the reference point) low-passed at
/// `cutoff_hz` ([`SMOOTH_HZ`]); the root's velocities as they were.
///
/// # Panics
/// When the cutoff is not under 30 Hz (half of 60 fps).
fn joints_low_passed(frames: &[FeatureFrame], cutoff_hz: f64) -> Vec<FeatureFrame> {
    let mut out = frames.to_vec();
    for c in 3..3 * (JOINT_COUNT + 1) {
        let signal: Vec<f64> = frames.iter().map(|f| f[c]).collect();
        let low = mocap_dataset::filter::low_pass_signal(&signal, cutoff_hz, 60.0);
        for (frame, value) in out.iter_mut().zip(low) {
            frame[c] = value;
        }
    }
    out
}

/// `frames` with the slow part (under `cutoff_hz`) of every joint's place relative to the
/// reference point taken from `guide` (frame by frame; frames past its end keep their own):
/// the guide's posture, `frames`' motion about it. Each coordinate moves by the difference
/// between the two low-passed, so what `frames` carry above the cutoff stays theirs. The
/// root's velocities are left as they are ([`with_path_of`] gives the path).
///
/// Why: the network's answer stands furthest from the baseline's in its slowest part, a
/// posture it was not trained on. Measured in session 16 (session 14's hour model, clips
/// never trained on, arms 0.8 / legs 1.3; the output's distance to the baseline, cm, with the
/// slow part under 0.5, 1, 2, 3, 6 Hz taken from the guide): 30 Bandai validation clips 2.41
/// with none of it, 1.40, 1.08, 0.73, 0.52, 0.27; 13 CMU clips 9.12, 4.01, 2.84, 1.63, 1.07,
/// 0.51.
///
/// # Panics
/// When the cutoff is not between 0 and 30 Hz (half of 60 fps).
fn with_posture_of(
    frames: &[FeatureFrame],
    guide: &[FeatureFrame],
    cutoff_hz: f64,
) -> Vec<FeatureFrame> {
    let shared = frames.len().min(guide.len());
    let mut out = frames.to_vec();
    for c in 3..3 * (JOINT_COUNT + 1) {
        let difference: Vec<f64> = (0..shared).map(|t| guide[t][c] - frames[t][c]).collect();
        let slow = mocap_dataset::filter::low_pass_signal(&difference, cutoff_hz, 60.0);
        for (frame, shift) in out.iter_mut().zip(slow) {
            frame[c] += shift;
        }
    }
    out
}

/// Positions rebuilt from features start at the origin facing +Z; this puts them where the
/// baseline's motion starts, so that both can be compared and drawn together.
fn place(frames: &[FeatureFrame], start: &[Positions]) -> Vec<Positions> {
    let (positions, _) = positions_from_features(frames);
    let origin = trajectory(start);
    let (point, facing) = (origin.points[0], origin.facing[0]);
    let turn = Rotation3::from_axis_angle(&Vector3::y_axis(), facing);
    positions
        .iter()
        .map(|frame| frame.map(|p| turn * p + Vector3::new(point.x, 0.0, point.z)))
        .collect()
}

/// The feet the optimizer and the planting hold: found on the source low-passed, so that
/// capture noise does not flicker them, then grown to the raw source's ends of each contact
/// (ARCHITECTURE.md).
fn held_contacts(baseline: &Baseline) -> Vec<[bool; 4]> {
    let low_passed = mocap_skeleton::foot_contacts(&mocap_dataset::filter::low_pass(
        &baseline.normalized.positions,
        CONTACT_CUTOFF_HZ,
        60.0,
    ));
    grown_contacts(&low_passed, &baseline.contacts)
}

/// The steps after the network and the optimizer, shared by the output and the guide-only
/// answer: `frames` placed on the guide's path (with `--root baseline`), the body fitted to
/// them, the feet planted (unless `--no-plant-feet`). Returns the motion and the fit's
/// reports.
fn fitted_and_planted(
    frames: &[FeatureFrame],
    guide: &Guide,
    body: &Body,
    contacts: &[[bool; 4]],
    optimizer: &OptimizerArgs,
) -> (Motion, Vec<IkReport>) {
    let placed = placed_on_path(frames, guide, optimizer.root);
    let mut weights = [1.0; JOINT_COUNT];
    if optimizer.root == RootPath::Baseline {
        weights[joint::HIPS] = HIPS_FIT_WEIGHT;
    }
    let (mut motion, fit) = fit_body(body, &placed, &weights, fitting_ik());
    if !optimizer.no_plant_feet {
        motion = plant_feet_rolling_at(
            body.clone(),
            &body.ratios_to(&Body::reference()),
            motion,
            contacts,
            leg_ik(),
            optimizer.pitch_follow_hz(guide.raw_share),
        )
        .motion;
    }
    (motion, fit)
}

/// `frames` as world positions where the guide starts, on the guide's path with `--root
/// baseline` ([`with_path_of`]), on their own with `--root network`.
fn placed_on_path(frames: &[FeatureFrame], guide: &Guide, root: RootPath) -> Vec<Positions> {
    match root {
        RootPath::Baseline => place(
            &with_path_of(frames, &guide.features, guide.clean_share),
            &guide.positions,
        ),
        RootPath::Network => place(frames, &guide.positions),
    }
}

/// The baseline's answer that guides the optimizer ([`guide_positions`]): its positions,
/// their features, and how much of it is the baseline on the source as it is.
#[derive(Debug)]
struct Guide {
    positions: Vec<Positions>,
    features: Vec<FeatureFrame>,
    raw_share: f64,
    /// How clean the source is ([`source_fast_share`]), whichever guide was chosen.
    clean_share: f64,
    /// The feet the optimizer and the planting hold ([`held_contacts`]): the source's, or
    /// the denoised baseline's where that is the guide.
    contacts: Vec<[bool; 4]>,
}

impl Guide {
    /// The guide of `baseline` on `body`; `cleaned` is its cleaned baseline where the caller
    /// has made it already ([`guide_positions`]).
    fn new(
        baseline: &Baseline,
        body: &Body,
        optimizer: &OptimizerArgs,
        cleaned: Option<&Baseline>,
    ) -> anyhow::Result<Guide> {
        let clean_share = source_fast_share(baseline);
        // The denoiser, white noise or smoothed on the way: since session 21 its choice reads
        // the noise over time too, and for noise under 15 Hz the denoised guide stood nearer
        // the clean motion than the filtered one (ARCHITECTURE.md, mocap-nn).
        let denoiser = optimizer.loaded_denoiser.as_deref();
        let noisy = optimizer.guide.raw_share(clean_share) < 1.0;
        let denoised = denoiser.is_some() && noisy;
        let made;
        let cleaned = match cleaned {
            None if denoised => {
                made = cleaned_baseline(baseline, body, denoiser)?;
                Some(&made)
            }
            given => given,
        };
        let (positions, raw_share) = guide_positions(
            baseline,
            body,
            optimizer.guide,
            clean_share,
            denoiser,
            cleaned,
        )?;
        // A denoised guide holds the feet where the denoised baseline finds them: on the
        // noisy source, low-passed, they stood further from the clean motion (1 cm of
        // jitter, arms 0.8 / legs 1.3: the output 0.623 -> 0.588 cm from the clean baseline
        // on 13 CMU clips, 0.460 -> 0.446 on 30 Bandai validation clips, 0.633 -> 0.627 on 24
        // runs, at 3 to 10 % more skating, still under the filtered baseline's). The filtered
        // guide's own contacts did not help (CMU 0.691 -> 0.694, skating 3.82 -> 4.50).
        let contacts = match cleaned {
            Some(cleaned) if denoised => held_contacts(cleaned),
            _ => held_contacts(baseline),
        };
        Ok(Guide {
            features: features(&positions),
            positions,
            contacts,
            raw_share,
            clean_share,
        })
    }
}

/// Runs the network and the optimizer over the baseline's normalized clip. `cleaned`: the
/// baseline's [`cleaned_baseline`] with `optimizer`'s denoiser, where the caller has made it
/// already (`eval` and `demo` measure it), so that a noisy source's guide is not made again.
pub(crate) fn retarget_with_model(
    trained: &TrainedModel,
    baseline: &Baseline,
    body: &Body,
    optimizer: &OptimizerArgs,
    cleaned: Option<&Baseline>,
    show_progress: bool,
) -> anyhow::Result<ModelRetarget> {
    optimizer.check()?;
    // The network knows a body by its five ratios; the fit after it gives every bone the
    // body's own length.
    let ratios = &body.ratios_to(&Body::reference());
    let source = features(&baseline.normalized.positions);
    let frames = source.len();
    let window = trained.model.config.frames;
    let windows = mocap_latent_opt::window_starts(frames.max(window), window).len();
    let bar = if show_progress {
        ProgressBar::new(windows as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "optimizing [{bar:30}] {pos}/{len} windows, {elapsed_precise}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let tick = || bar.inc(1);
    // The baseline's answer guides the optimizer (its pose for the pose term, its path for
    // the feet) and gives the output its path and slow posture (ARCHITECTURE.md).
    let guide = Guide::new(baseline, body, optimizer, cleaned)?;
    let contacts = guide.contacts.clone();
    let mut result = retarget_clip(
        &trained.model,
        &trained.stats,
        Inputs::new(&source, &contacts).with_guide(&guide.features),
        ratios,
        &optimizer.options(guide.raw_share),
        &tick,
    )?;
    bar.finish_and_clear();
    if optimizer.smooth_hz > 0.0 {
        result.optimized = joints_low_passed(&result.optimized, optimizer.smooth_hz);
    }
    let posture_hz = optimizer.posture_hz(guide.raw_share);
    let posed = if posture_hz > 0.0 {
        with_posture_of(&result.optimized, &guide.features, posture_hz)
    } else {
        result.optimized.clone()
    };
    let (motion, fit) = fitted_and_planted(&posed, &guide, body, &contacts, optimizer);
    Ok(ModelRetarget {
        positions: body_positions(&motion),
        motion,
        first_positions: place(&result.first, &guide.positions),
        optimized_positions: placed_on_path(&result.optimized, &guide, optimizer.root),
        windows: result,
        fit,
        guide,
        contacts,
    })
}

/// The cutoff `demo` refines the baseline at, and the README's: of 6, 12 and 20 Hz the one
/// whose feet skated least and left the floor least abruptly ([`refined_baseline`]).
pub(crate) const REFINE_HZ: f64 = 12.0;

/// The baseline refined by the output's steps with no network (`retarget --refine-hz`): its
/// answer (the filtered baseline's on a noisy source, as `--guide` decides), each joint's
/// place about the reference point low-passed at `refine_hz`, placed on its own path (whole
/// on a clean source), the body fitted and the feet planted again as the output's are.
/// Measured in session 17 at 12 Hz (clips never trained on, arms 0.8 / legs 1.3; Bandai
/// validation / Bandai runs / CMU): 0.18 / 0.25 / 0.28 cm from the baseline's joints, skating
/// 1.70 / 5.29 / 3.14 cm/s against the baseline's 2.52 / 8.02 / 4.70, jerk 29 / 84 / 49 k
/// cm/s³ against 59 / 238 / 80, lift-off 2.68 / 4.88 / 4.67 k cm/s² against 2.75 / 5.64 /
/// 5.93, the path within 0.001 cm a frame of the source's. The network's output with its
/// posture under 12 Hz the guide's stood level with it (0.19 / 0.26 / 0.29 cm, skating 1.69 /
/// 5.25 / 3.14); with the default 2 Hz, 0.72 / 2.35 / 1.62 cm, skating 2.07 / 6.41 / 3.82.
/// The baseline on the source low-passed at 12 Hz instead (`--low-pass 12`) is smoother
/// still (jerk 16 / 53 / 33 k) but its feet skate more than the baseline's (2.89 / 11.08 /
/// 4.79) and its path strays (0.034 / 0.122 / 0.050 cm a frame).
///
/// # Panics
/// When `refine_hz` is not between 0 and 30 Hz (half of 60 fps).
pub(crate) fn refined_baseline(
    baseline: &Baseline,
    body: &Body,
    optimizer: &OptimizerArgs,
    refine_hz: f64,
    cleaned: Option<&Baseline>,
) -> anyhow::Result<Motion> {
    let guide = Guide::new(baseline, body, optimizer, cleaned)?;
    Ok(guide_refitted(
        &guide,
        &guide.contacts,
        body,
        optimizer,
        refine_hz,
    ))
}

/// The guide's own answer through the output's steps ([`fitted_and_planted`]) with `contacts`,
/// each joint's place about the reference point low-passed at `smooth_hz` first (0: as it
/// is): `guide-only` and the refined baseline.
fn guide_refitted(
    guide: &Guide,
    contacts: &[[bool; 4]],
    body: &Body,
    optimizer: &OptimizerArgs,
    smooth_hz: f64,
) -> Motion {
    let smoothed;
    let frames = if smooth_hz > 0.0 {
        smoothed = joints_low_passed(&guide.features, smooth_hz);
        &smoothed
    } else {
        &guide.features
    };
    fitted_and_planted(frames, guide, body, contacts, optimizer).0
}

/// The output's steps with the network left out: the guide itself placed on its own path,
/// fitted and planted as the output is ([`fitted_and_planted`]) with the same `contacts`.
/// What the network adds to the output is the difference between the two (`eval`'s
/// `guide-only` row).
fn guide_only_positions(
    guide: &Guide,
    contacts: &[[bool; 4]],
    body: &Body,
    optimizer: &OptimizerArgs,
) -> Vec<Positions> {
    body_positions(&guide_refitted(guide, contacts, body, optimizer, 0.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_dataset::retarget_positions_onto;

    /// The reference body's T-pose walking a curve: turned by `turn + a` and placed at
    /// `at(a)` on frame `t`, with `a = 0.01 t`.
    fn walking_a_curve(
        frames: usize,
        turn: f64,
        at: impl Fn(f64) -> Vector3<f64>,
    ) -> Vec<Positions> {
        let pose = Body::reference().tpose();
        (0..frames)
            .map(|t| {
                let a = 0.01 * t as f64;
                let rotation = Rotation3::from_axis_angle(&Vector3::y_axis(), turn + a);
                pose.map(|p| rotation * p + at(a))
            })
            .collect()
    }

    #[test]
    fn a_pose_on_another_path_takes_its_hips_but_not_their_wavering() {
        // Two different motions: a T-pose walking a curve, and the same pose swaying, crouched
        // and stepping sideways on a straight line.
        let pose = Body::reference().tpose();
        let curve = walking_a_curve(240, 0.0, |a| Vector3::new(50.0 * a.sin(), 0.0, 80.0 * a));
        let sway: Vec<Positions> = (0..240)
            .map(|t| {
                let a = 0.05 * t as f64;
                let lean = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.1 * a.sin());
                pose.map(|p| lean * p + Vector3::new(3.0 * a.cos(), -2.0, 0.5 * t as f64))
            })
            .collect();
        let (pose_frames, path) = (features(&sway), features(&curve));
        let moved = with_path_of(&pose_frames, &path, 1.0);
        let hips = 3 * (1 + joint::HIPS);
        for (t, ((m, p), own)) in moved.iter().zip(&path).zip(&pose_frames).enumerate() {
            for k in [VELOCITY_X, VELOCITY_Z, YAW_VELOCITY] {
                assert!((m[k] - p[k]).abs() < 1e-12, "frame {t} channel {k}");
            }
            // The path's Hips (their slow motion passes the filter; less closely within a few
            // frames of either end, where the reference point's smoothing runs out of frames
            // and the Hips move quickly about it), every joint's place across the floor
            // relative to the Hips, the upper body's height relative to them, and the feet's
            // own heights.
            let off = if (8..232).contains(&t) { 0.05 } else { 1.0 };
            for k in [hips, hips + 1, hips + 2] {
                assert!((m[k] - p[k]).abs() < off, "frame {t}: {} vs {}", m[k], p[k]);
            }
            for point in 1..=JOINT_COUNT {
                let relative = |f: &FeatureFrame, axis: usize| f[3 * point + axis] - f[hips + axis];
                for axis in [0, 2] {
                    assert!((relative(m, axis) - relative(own, axis)).abs() < 1e-9);
                }
                match RISE_WITH_HIPS[point - 1] {
                    1.0 => assert!((relative(m, 1) - relative(own, 1)).abs() < 1e-9),
                    0.0 => assert!((m[3 * point + 1] - own[3 * point + 1]).abs() < 1e-9),
                    _ => {}
                }
            }
        }
        // A clean path's fast motion (a 12 Hz wiggle of 0.3 cm across the floor) is taken
        // whole: the Hips travel exactly the path's there.
        let mut wiggling = path.clone();
        for (t, frame) in wiggling.iter_mut().enumerate() {
            frame[hips] += 0.3 * (std::f64::consts::TAU * 12.0 * t as f64 / 60.0).sin();
        }
        let wiggled = with_path_of(&pose_frames, &wiggling, 1.0);
        for (t, (m, p)) in wiggled.iter().zip(&wiggling).enumerate().skip(10).take(220) {
            assert!(
                (m[hips] - p[hips]).abs() < 1e-9,
                "frame {t}: {} vs {}",
                m[hips],
                p[hips]
            );
        }
        // White noise of 0.5 cm on the path's Hips, as a noisy capture's: its fast part is not
        // taken (taken whole, the Hips would step 0.56 cm a frame on average more than
        // `moved`'s; its part under 6 Hz alone moves them 0.05).
        let mut rng = mocap_nn::Rng::new(5);
        let mut noisy = path.clone();
        for frame in &mut noisy {
            frame[hips] += 0.5 * rng.normal();
            frame[hips + 2] += 0.5 * rng.normal();
        }
        // The noise rule calls it noisy, and the difference's fast part is not taken.
        let share = fast_hips_share(hips_noise(&noisy));
        assert!(share.abs() < 1e-12, "{} cm of noise", hips_noise(&noisy));
        let denoised = with_path_of(&pose_frames, &noisy, share);
        for k in [hips, hips + 2] {
            let off: Vec<f64> = denoised
                .iter()
                .zip(&moved)
                .map(|(a, b)| a[k] - b[k])
                .collect();
            let step = off.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f64>() / 239.0;
            assert!(step < 0.1, "channel {k}: {step} cm a frame");
        }
        // The path's Hips shaking by 1 cm frame to frame, as a noisy capture's would: the
        // moved pose does not shake with them.
        let mut shaking = path.clone();
        for (t, frame) in shaking.iter_mut().enumerate() {
            frame[hips] += if t % 2 == 0 { 1.0 } else { -1.0 };
        }
        let share = fast_hips_share(hips_noise(&shaking));
        assert!(share.abs() < 1e-12, "{} cm of noise", hips_noise(&shaking));
        let shaken = with_path_of(&pose_frames, &shaking, share);
        for (t, (a, b)) in shaken.iter().zip(&moved).enumerate().skip(10).take(220) {
            assert!(
                (a[hips] - b[hips]).abs() < 0.05,
                "frame {t}: {} vs {}",
                a[hips],
                b[hips]
            );
        }
    }

    #[test]
    fn a_noisy_source_is_guided_by_the_filtered_baseline_and_a_clean_one_by_its_own() {
        let body = Body::reference().scaled(&[0.8, 0.8, 1.3, 1.3, 1.0]);
        let walk = crate::synthetic::synthetic_walk(6.0);
        let clean = retarget_positions_onto(&walk, &body).unwrap();
        use mocap_dataset::measures::mean_joint_distance;
        // Clean capture: the baseline's own answer, untouched.
        let (guide, share) = guide_positions(
            &clean,
            &body,
            GuideChoice::Auto,
            source_fast_share(&clean),
            None,
            None,
        )
        .unwrap();
        assert_eq!((guide, share), (clean.retargeted.positions.clone(), 1.0));
        // 1 cm of capture noise: the baseline on the low-passed source, which stands nearer
        // the clean baseline than the noisy baseline does.
        for seed in [1, 2] {
            let jittered = crate::eval::jittered(&walk, 1.0, 0.0, seed);
            let noisy = retarget_positions_onto(&jittered, &body).unwrap();
            let (guide, share) = guide_positions(
                &noisy,
                &body,
                GuideChoice::Auto,
                source_fast_share(&noisy),
                None,
                None,
            )
            .unwrap();
            let filtered = guide_positions(
                &noisy,
                &body,
                GuideChoice::Filtered,
                source_fast_share(&noisy),
                None,
                None,
            )
            .unwrap();
            assert_eq!((&guide, share), (&filtered.0, 0.0));
            // It is `eval`'s filtered baseline, the source itself low-passed and grounded on
            // the noisy source's floor: the same positions to the last bit.
            let eval_filtered = retarget_cleaned_onto(
                &low_pass(&jittered, EVAL_CUTOFF_HZ, 60.0),
                noisy.normalized.grounding(),
                &body,
            )
            .unwrap();
            assert_eq!(guide, eval_filtered.retargeted.positions);
            let (guided, copied) = (
                mean_joint_distance(&guide, &clean.retargeted.positions),
                mean_joint_distance(&noisy.retargeted.positions, &clean.retargeted.positions),
            );
            // 0.67-0.75 against 1.18-1.36 cm (0.72-0.76 before session 17, when the guide
            // was the normalized clip low-passed). Until session 15 the floor was the lowest
            // sample, which the noise sinks, and both floated: 0.94 against 2.12-2.34, so
            // this asked for under half; the floor now averaged, the noisy baseline gained
            // more than the guide did.
            assert!(
                guided < 0.7 * copied && guided < 0.8,
                "seed {seed}: {guided} vs {copied} cm"
            );
            // `raw` keeps the noise.
            let raw = guide_positions(
                &noisy,
                &body,
                GuideChoice::Raw,
                source_fast_share(&noisy),
                None,
                None,
            )
            .unwrap();
            assert_eq!(raw, (noisy.retargeted.positions.clone(), 1.0));
        }
    }

    #[test]
    fn noise_smoothed_on_the_way_is_told_from_clean_capture_and_from_white_noise() {
        let body = Body::reference().scaled(&[0.8, 0.8, 1.3, 1.3, 1.0]);
        let walk = crate::synthetic::synthetic_walk(8.0);
        let clean = retarget_positions_onto(&walk, &body).unwrap();
        assert!(source_hips_band(&clean) < HIPS_BAND_NOISE_CM[0] / 3.0);
        assert_eq!(source_fast_share(&clean).to_bits(), 1f64.to_bits());
        for seed in [1, 2] {
            // White: both estimates see it.
            let white =
                retarget_positions_onto(&crate::eval::jittered(&walk, 1.0, 0.0, seed), &body)
                    .unwrap();
            assert_eq!(source_fast_share(&white).to_bits(), 0f64.to_bits());
            assert!(
                source_hips_band(&white) > HIPS_BAND_NOISE_CM[1],
                "seed {seed}"
            );
            // Low-passed at 15 Hz: the white estimate reads under its noisy threshold, the
            // band over its own.
            let smooth =
                retarget_positions_onto(&crate::eval::jittered(&walk, 1.0, 15.0, seed), &body)
                    .unwrap();
            let white_estimate = source_hips_noise(&smooth);
            assert!(
                white_estimate < FAST_HIPS_NOISE_CM[1],
                "seed {seed}: {white_estimate} cm"
            );
            assert!(
                source_hips_band(&smooth) > HIPS_BAND_NOISE_CM[1],
                "seed {seed}"
            );
            assert_eq!(source_fast_share(&smooth).to_bits(), 0f64.to_bits());
        }
    }

    #[test]
    fn the_slow_posture_is_the_guides_and_the_motion_above_it_stays_the_networks() {
        // The guide walks a curve; the network's answer stands off it by a random posture
        // (a constant and a 0.2 Hz sway per coordinate, up to 5 cm each), moves with a 8 Hz
        // motion of its own (1 cm) and has root velocities of its own. The cutoff lies between
        // the two (session 16's default; since session 22's the network keeps less).
        const CUTOFF_HZ: f64 = 2.0;
        let guide = features(&walking_a_curve(300, 0.4, |a| {
            Vector3::new(50.0 * a, 0.0, 10.0 * a)
        }));
        let wave = |hz: f64, t: usize, phase: f64| {
            (std::f64::consts::TAU * hz * t as f64 / 60.0 + phase).sin()
        };
        for seed in 1..=4 {
            let mut rng = mocap_nn::Rng::new(seed);
            let mut draw = |scale: f64| scale * (2.0 * rng.uniform() - 1.0);
            let posture: Vec<[f64; 4]> = (0..FEATURE_COUNT)
                .map(|_| [draw(5.0), draw(5.0), draw(3.0), draw(3.0)])
                .collect();
            let fast = |t: usize, c: usize| wave(8.0, t, posture[c][2]);
            let network: Vec<FeatureFrame> = guide
                .iter()
                .enumerate()
                .map(|(t, g)| {
                    std::array::from_fn(|c| {
                        let [offset, sway, phase, _] = posture[c];
                        g[c] + offset + sway * wave(0.2, t, phase) + fast(t, c)
                    })
                })
                .collect();
            let out = with_posture_of(&network, &guide, CUTOFF_HZ);
            for t in 0..300 {
                for c in 0..FEATURE_COUNT {
                    match c {
                        // The guide's posture with the network's fast motion about it: the
                        // Butterworth lets (2/8)^4 of the 8 Hz through and holds back
                        // (0.2/2)^4 of the sway. Within 0.4 s of either end the filter is
                        // still starting from that end's difference, fast part and all
                        // (measured: up to 0.7 cm, gone by frame 22).
                        3..66 => {
                            let off = out[t][c] - (guide[t][c] + fast(t, c));
                            let bound = if (30..270).contains(&t) { 0.02 } else { 1.0 };
                            assert!(
                                off.abs() < bound,
                                "seed {seed} frame {t} channel {c}: {off}"
                            );
                        }
                        // The root's velocities (and the unused first values) are the network's.
                        _ => assert!(out[t][c].to_bits() == network[t][c].to_bits()),
                    }
                }
            }
            // Frames past the guide's end keep their own pose.
            let shorter = with_posture_of(&network, &guide[..200], CUTOFF_HZ);
            assert_eq!(&shorter[200..], &network[200..]);
            // A constant posture goes at every frame, the ends too (the filter starts from the
            // first frame's difference); with no difference the answer is the network's own.
            let offset: Vec<FeatureFrame> = guide
                .iter()
                .map(|g| std::array::from_fn(|c| g[c] + posture[c][0]))
                .collect();
            let moved = with_posture_of(&offset, &guide, CUTOFF_HZ);
            for (t, (m, g)) in moved.iter().zip(&guide).enumerate() {
                for c in 3..66 {
                    assert!(
                        (m[c] - g[c]).abs() < 1e-9,
                        "seed {seed} frame {t} channel {c}"
                    );
                }
            }
            assert_eq!(with_posture_of(&guide, &guide, CUTOFF_HZ), guide);
        }
    }

    /// The optimizer's flags as the command line parses `args`.
    fn parse(args: &[&str]) -> OptimizerArgs {
        #[derive(clap::Parser)]
        struct Flags {
            #[command(flatten)]
            optimizer: OptimizerArgs,
        }
        let all = [&["mocap"][..], args].concat();
        <Flags as clap::Parser>::try_parse_from(all)
            .unwrap()
            .optimizer
    }

    #[test]
    fn guide_only_is_the_baseline_refitted_and_planted_on_its_own_path() {
        use mocap_dataset::measures::{MeasureContext, measure, root_velocity};
        let body = Body::reference().scaled(&[0.8, 0.8, 1.3, 1.3, 1.0]);
        let walk = crate::synthetic::synthetic_walk(4.0);
        let baseline = retarget_positions_onto(&walk, &body).unwrap();
        let optimizer = parse(&[]);
        let guide = Guide::new(&baseline, &body, &optimizer, None).unwrap();
        let positions = guide_only_positions(&guide, &held_contacts(&baseline), &body, &optimizer);
        let velocity = root_velocity(&baseline.normalized.positions, 1.3);
        let context = MeasureContext {
            body: &body,
            contacts: &baseline.contacts,
            root_velocity: &velocity,
            fps: 60.0,
        };
        let own = measure(&positions, &context, Some(&baseline.retargeted.positions));
        let reference = measure(&baseline.retargeted.positions, &context, None);
        // Every bone the body's, the path the baseline's, the joints where the baseline's are
        // but for the planting's own differences, the feet no less still. Measured: bones
        // 1e-12 %, the path 3e-6 cm a frame, 0.004 cm from the baseline's joints, skating
        // 0.0001 cm/s against the baseline's 0.13 (its feet planted again, with the output's
        // contacts and roll).
        assert!(own.bone_error_max_percent < 1e-6, "{own:?}");
        assert!(own.trajectory_error_cm_per_frame < 1e-4, "{own:?}");
        assert!(own.position_error_cm.unwrap() < 0.05, "{own:?}");
        assert!(
            own.foot_skating_cm_per_s <= reference.foot_skating_cm_per_s,
            "{own:?} against {reference:?}"
        );
    }

    #[test]
    fn held_feet_roll_slowly_only_where_the_output_keeps_the_networks_posture() {
        let same = |a: f64, b: f64| assert!((a - b).abs() < 1e-12, "{a} Hz, not {b}");
        // The defaults: the guide's posture on both sides, so the guide's roll whatever the
        // source's noise.
        let defaults = parse(&[]);
        for share in [0.0, 0.3, 1.0] {
            same(defaults.pitch_follow_hz(share), GUIDE_PITCH_FOLLOW_HZ);
        }
        // Session 16's clean posture (the network's above 2 Hz): the network's slow roll on a
        // clean source, the guide's on a noisy one, blended between.
        let network = parse(&["--posture-hz", "2"]);
        same(network.pitch_follow_hz(1.0), NETWORK_PITCH_FOLLOW_HZ);
        same(network.pitch_follow_hz(0.0), GUIDE_PITCH_FOLLOW_HZ);
        same(
            network.pitch_follow_hz(0.5),
            0.5 * (NETWORK_PITCH_FOLLOW_HZ + GUIDE_PITCH_FOLLOW_HZ),
        );
        // 0 is the network's whole posture; the threshold itself is the guide's.
        same(
            parse(&["--noisy-posture-hz", "0"]).pitch_follow_hz(0.0),
            NETWORK_PITCH_FOLLOW_HZ,
        );
        let at = GUIDE_FEET_POSTURE_HZ.to_string();
        same(
            parse(&["--posture-hz", &at]).pitch_follow_hz(1.0),
            GUIDE_PITCH_FOLLOW_HZ,
        );
    }

    #[test]
    fn the_posture_cutoff_is_the_clean_guides_or_the_filtered_ones_and_blends_between() {
        let same = |a: f64, b: f64| assert!((a - b).abs() < 1e-12, "{a} Hz, not {b}");
        let defaults = parse(&[]);
        same(defaults.posture_hz(1.0), POSTURE_HZ);
        same(defaults.posture_hz(0.0), NOISY_POSTURE_HZ);
        // Since session 22 the two defaults are one cutoff; two others blend.
        let apart = parse(&["--posture-hz", "2", "--noisy-posture-hz", "12"]);
        same(apart.posture_hz(1.0), 2.0);
        same(apart.posture_hz(0.0), 12.0);
        same(apart.posture_hz(0.25), 9.5);
        // 0 is the network's own posture where that flag's guide is: `--posture-hz 0` on a
        // clean source and between (a noisy one keeps `--noisy-posture-hz`), and back.
        let own = parse(&["--posture-hz", "0"]);
        same(own.posture_hz(1.0), 0.0);
        same(own.posture_hz(0.5), 0.0);
        same(own.posture_hz(0.0), NOISY_POSTURE_HZ);
        let own_noisy = parse(&["--noisy-posture-hz", "0"]);
        same(own_noisy.posture_hz(0.0), 0.0);
        same(own_noisy.posture_hz(1.0), POSTURE_HZ);
        assert!(parse(&["--noisy-posture-hz", "30"]).check().is_err());
    }

    #[test]
    fn whether_a_source_is_noisy_does_not_hang_on_the_body_it_goes_to() {
        // The synthetic walk, clean and with 0.1 and 0.3 cm of jitter, onto long legs, short
        // legs and a long spine: one noise figure for all three (measured on the target body,
        // as until session 16, it went with the legs' ratio: 1.625 times on legs 1.3 what it
        // was on legs 0.8), and clean is clean, 0.3 cm noisy.
        let walk = crate::synthetic::synthetic_walk(6.0);
        let bodies = [
            [0.8, 0.8, 1.3, 1.3, 1.0],
            [1.3, 1.3, 0.8, 0.8, 1.0],
            [1.0, 1.0, 1.0, 1.0, 1.5],
        ];
        for (cm, share) in [(0.0, Some(1.0)), (0.1, None), (0.3, Some(0.0))] {
            let source = crate::eval::jittered(&walk, cm, 0.0, 7);
            let baselines: Vec<Baseline> = bodies
                .iter()
                .map(|ratios| {
                    retarget_positions_onto(&source, &Body::reference().scaled(ratios)).unwrap()
                })
                .collect();
            let noise: Vec<f64> = baselines.iter().map(source_hips_noise).collect();
            assert!(
                noise.iter().all(|n| (n - noise[0]).abs() < 1e-9),
                "{cm} cm of jitter: {noise:?}"
            );
            if let Some(share) = share {
                for baseline in &baselines {
                    let own = source_fast_share(baseline);
                    assert!(
                        (own - share).abs() < 1e-12,
                        "{cm} cm: {noise:?}, share {own}"
                    );
                }
            }
        }
    }

    #[test]
    fn contacts_grow_to_the_raw_ends_of_each_step_but_take_no_flicker() {
        // One foot point: the low-passed flags hold frames 3..7; the raw ones start at 1, end
        // at 8, and flicker at 11 and 13 with nothing low-passed there.
        let flags = |on: &[usize]| -> Vec<[bool; 4]> {
            (0..16)
                .map(|t| [on.contains(&t), false, false, false])
                .collect()
        };
        let low = flags(&[3, 4, 5, 6]);
        let raw = flags(&[1, 2, 3, 4, 5, 7, 8, 11, 13]);
        let grown = grown_contacts(&low, &raw);
        assert_eq!(grown, flags(&[1, 2, 3, 4, 5, 6, 7, 8]));
        // Contacts of the raw source alone, or none of it, change nothing.
        assert_eq!(grown_contacts(&low, &flags(&[])), low);
        assert_eq!(grown_contacts(&flags(&[]), &raw), flags(&[]));
    }

    #[test]
    fn placed_features_land_on_the_motion_they_came_from() {
        // Walking a curve: the rebuilt positions must start where the motion starts and follow it.
        let motion = walking_a_curve(200, 0.7, |a| {
            Vector3::new(30.0 + 100.0 * a.sin(), 0.0, -20.0 + 100.0 * (1.0 - a.cos()))
        });
        let placed = place(&features(&motion), &motion);
        let worst = motion
            .iter()
            .zip(&placed)
            .flat_map(|(a, b)| a.iter().zip(b).map(|(p, q)| (p - q).norm()))
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "placed {worst} cm away");
    }

    #[test]
    fn the_low_pass_takes_the_buzz_off_the_joints_and_leaves_the_path() {
        // A walk along a curve, every joint shaking 1 cm at 20 Hz (the decoder's buzz is
        // there) and swaying 10 cm at 1 Hz (motion).
        let motion = walking_a_curve(300, 0.4, |a| Vector3::new(50.0 * a, 0.0, 10.0 * a));
        let clean = features(&motion);
        let wave = |hz: f64, t: usize| (std::f64::consts::TAU * hz * t as f64 / 60.0).sin();
        let with = |buzz: f64| -> Vec<FeatureFrame> {
            clean
                .iter()
                .enumerate()
                .map(|(t, f)| {
                    std::array::from_fn(|c| match c {
                        3..66 => f[c] + 10.0 * wave(1.0, t) + buzz * wave(20.0, t),
                        _ => f[c],
                    })
                })
                .collect()
        };
        let smoothed = joints_low_passed(&with(1.0), SMOOTH_HZ);
        let swaying = with(0.0);
        for t in 30..270 {
            for c in 0..FEATURE_COUNT {
                let off = (smoothed[t][c] - swaying[t][c]).abs();
                match c {
                    // The sway passes all but its Butterworth loss, (1/8)^4 of it; the buzz
                    // is cut to a few hundredths.
                    3..66 => assert!(off < 0.05, "frame {t} channel {c}: {off} cm off"),
                    // The root's velocities (and the unused first values) are untouched.
                    _ => assert!(off.abs() < 1e-12, "frame {t} channel {c} changed"),
                }
            }
        }
    }
}
