//! What a retargeting run does, as data: the method and every tuned value on its path.
//!
//! [`RetargetConfig::default`] holds the measured defaults, [`RetargetConfig::paper`] the
//! paper's prediction phase exactly. Both serialize (serde), so a TOML file can set any field
//! and a run can print what it used; a field left out of a file keeps its default.

use std::fmt;
use std::str::FromStr;

use mocap_latent_opt::{
    LatentInit, ObjectiveWeights, OptimizeOptions, Solver, TrajectoryReference,
};
use serde::{Deserialize, Serialize};

use crate::error::PipelineError;

/// How a clip is retargeted, each method named for what it does.
///
/// The default is the baseline. The refined baseline's feet skate less and its motion jerks
/// less on every set of clips measured, but its low-passes run across a capture reset (the
/// whole pose jumping in one frame) and smear it into sliding feet and a foot under the floor,
/// which the baseline does not (docs/results.md).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The IK baseline: the normalized rotations copied onto the body, the legs placed by
    /// IK and the feet planted (SPEC.md's baseline).
    #[default]
    Baseline,
    /// The baseline refined by the network-guided pipeline's steps with no network: each
    /// joint's place about the root's path low-passed at [`RetargetConfig::refine_hz`], the
    /// body fitted, the feet planted again (not in the paper). On a noisy source, the cleaned
    /// baseline refined.
    RefinedBaseline,
    /// The baseline on the normalized source cleaned by a learned denoiser first (not in the
    /// paper): needs a denoiser.
    DenoisedBaseline,
    /// The paper's prediction phase: the network's answer, the kinematic optimizer on its
    /// latent code (L-BFGS, the bone, contact and trajectory terms), the network's own root
    /// path, then the IK fit that writes the BVH. Needs a model.
    Paper,
    /// The network and the optimizer guided by the baseline's answer (its pose, its path, its
    /// feet), then the steps of [`OutputConfig`]: what the project's measured defaults
    /// make of the paper's network (not in the paper). Needs a model.
    NetworkGuided,
}

impl Method {
    /// Every method, in the order a table lists them.
    pub const ALL: [Method; 5] = [
        Method::Baseline,
        Method::RefinedBaseline,
        Method::DenoisedBaseline,
        Method::Paper,
        Method::NetworkGuided,
    ];

    /// The name a command line or a TOML file gives it.
    pub fn name(self) -> &'static str {
        match self {
            Method::Baseline => "baseline",
            Method::RefinedBaseline => "refined-baseline",
            Method::DenoisedBaseline => "denoised-baseline",
            Method::Paper => "paper",
            Method::NetworkGuided => "network-guided",
        }
    }

    /// Whether the method runs the trained network.
    pub fn needs_model(self) -> bool {
        matches!(self, Method::Paper | Method::NetworkGuided)
    }

    /// One line on what the method does, for reports.
    pub fn describe(self) -> &'static str {
        match self {
            Method::Baseline => "IK baseline (no model)",
            Method::RefinedBaseline => {
                "IK baseline refined (no model): its joints low-passed about its path, the body fitted, the feet planted again"
            }
            Method::DenoisedBaseline => {
                "IK baseline (no model) on the normalized source cleaned by the denoiser"
            }
            Method::Paper => {
                "the paper's prediction: network + kinematic optimizer on its own path, the body fitted by IK"
            }
            Method::NetworkGuided => {
                "network + kinematic optimizer guided by the baseline, its slow posture and path the baseline's, the feet planted"
            }
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = PipelineError;

    fn from_str(name: &str) -> Result<Method, PipelineError> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == name)
            .ok_or_else(|| PipelineError::Config {
                field: "method".into(),
                why: format!(
                    "no method `{name}`; the methods are {}",
                    Method::ALL.map(Method::name).join(", ")
                ),
            })
    }
}

/// The optimizer's minimizer.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolverChoice {
    /// argmin's L-BFGS, More-Thuente line search, 10 correction pairs (the paper's).
    #[default]
    Lbfgs,
    /// Plain Adam, learning rate 0.01.
    Adam,
    /// argmin's nonlinear conjugate gradient (Polak-Ribière).
    Cg,
    /// argmin's steepest descent.
    SteepestDescent,
}

/// Whose path the network's output root travels.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RootPath {
    /// The guide's: the scaled source's path, as the baseline travels it.
    #[default]
    Baseline,
    /// The optimized answer's own (the paper's), which drifts from the source's path.
    Network,
}

/// Which baseline's answer guides the optimizer (its pose, its path, its feet).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GuideChoice {
    /// The baseline on the source as it is where the source is clean, on the source cleaned
    /// (low-passed, or denoised where a denoiser is given) where it is noisy, blended between,
    /// by [`NoiseRule`].
    #[default]
    Auto,
    /// The baseline on the source as it is.
    Raw,
    /// The baseline on the source cleaned.
    Filtered,
}

impl GuideChoice {
    /// How much of the guide (0 to 1) is the baseline on the source as it is, given how clean
    /// the source is (0 to 1, [`NoiseRule::clean_share`]).
    pub(crate) fn raw_share(self, clean_share: f64) -> f64 {
        match self {
            GuideChoice::Raw => 1.0,
            GuideChoice::Filtered => 0.0,
            GuideChoice::Auto => clean_share,
        }
    }
}

/// The rule that tells a noisy source from a clean one, by its Hips as normalized onto the
/// reference body (a property of the capture, the same whatever body it goes to). It decides
/// the guide and how much of the Hips' fastest motion the output takes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseRule {
    /// White noise (cm, x and z pooled, `white_noise_deviation`) on the Hips under which the
    /// source is clean and over which it is noisy, linearly between. Clean capture read 0.001
    /// to 0.075 cm on the clips of docs/results.md, 0.3 cm of jitter 0.124 to 0.667; these
    /// take every clean clip whole and none of 0.3 cm of jitter.
    pub white_noise_cm: [f64; 2],
    /// The band (Hz at 60 fps) of the Hips' motion where noise smoothed on the way shows and
    /// the white estimate does not see it: above most of the motion, below where such noise
    /// was cut.
    pub band_hz: [f64; 2],
    /// RMS (cm) of the Hips' motion in `band_hz` under which the source is clean and over
    /// which it is noisy. Clean capture read 0.001 to 0.050 cm, 1 cm of jitter low-passed at
    /// 8 to 15 Hz 0.075 to 0.279.
    pub band_noise_cm: [f64; 2],
}

impl Default for NoiseRule {
    fn default() -> Self {
        NoiseRule {
            white_noise_cm: [0.08, 0.12],
            band_hz: [8.0, 15.0],
            band_noise_cm: [0.055, 0.085],
        }
    }
}

/// The kinematic optimizer on the network's latent code (Section 3.2 of the paper).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OptimizerConfig {
    /// Iterations per window (0: the network's answer as it is).
    pub iterations: u64,
    /// The minimizer.
    pub solver: SolverChoice,
    /// Start the latent code from re-encoding the first prediction (the paper's "project
    /// back") instead of from the network's own latent code.
    pub project_back: bool,
    /// Hold the root's velocities to the source's (scaled by the legs, as the baseline does)
    /// instead of to the guide's path (with [`RootPath::Baseline`]) or to the network's
    /// first answer.
    pub source_trajectory: bool,
    /// The bone-length term's weight (the paper's lambda_b: 5).
    pub bone_weight: f64,
    /// The trajectory term's weight (the paper's lambda_t: 0.5).
    pub trajectory_weight: f64,
    /// The foot-contact term's weight (the paper's lambda_f: 5). With the pose term the feet
    /// are held by it against the pull of the baseline's pose; at 5 with pose 3 the Bandai
    /// bodies skated up to 1.42 times the baseline's.
    pub contact_weight: f64,
    /// The pose term's weight, towards the guide's pose (not in the paper: 0). Without it
    /// the output stood 5.2-6.6 cm from the baseline's joints on Bandai validation clips,
    /// with 3 2.4-2.7, its feet skating a little more.
    pub pose_weight: f64,
    /// The pose weight where the guide is the cleaned baseline (a noisy source): that guide
    /// stands nearer the clean motion than the network's answer does, so it pulls harder.
    /// Blended with `pose_weight` as the guide blends the two baselines.
    pub noisy_pose_weight: f64,
}

impl Default for OptimizerConfig {
    fn default() -> Self {
        OptimizerConfig {
            iterations: 100,
            solver: SolverChoice::Lbfgs,
            project_back: false,
            source_trajectory: false,
            bone_weight: 5.0,
            trajectory_weight: 0.5,
            contact_weight: 200.0,
            pose_weight: 3.0,
            noisy_pose_weight: 10.0,
        }
    }
}

/// The steps after the optimizer in [`Method::NetworkGuided`], and the same steps that
/// [`Method::RefinedBaseline`] runs on the baseline's answer. Cutoffs are Hz at 60 fps, 0 (off)
/// or under 30.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputConfig {
    /// Low-pass of the optimized answer's joints before the fit, against the decoder's buzz
    /// (the decoder carries 10 to 35 times the baseline's power above 9 Hz). At 8 Hz the
    /// output's jerk fell from 170 k to 25 k cm/s³ on Bandai validation clips.
    pub smooth_hz: f64,
    /// Below this cutoff the output's pose is its guide's, above it the network's (0: the
    /// network's whole posture). The network's answer stands furthest from the baseline in
    /// its slow posture, most on rigs unlike its training data.
    pub posture_hz: f64,
    /// The same cutoff where the guide is the cleaned baseline (a noisy source); blended with
    /// `posture_hz` as the guide blends the two baselines.
    pub noisy_posture_hz: f64,
    /// Whose path the output's root travels.
    pub root: RootPath,
    /// Plant the feet after the fit: the feet the source has in contact held where they land
    /// and kept above the floor by the baseline's leg IK (on Bandai validation clips it took
    /// skating from 22.7 to 3.6 cm/s).
    pub plant_feet: bool,
    /// The Hips' weight, against 1 for every other joint, in the IK fit when the root travels
    /// the baseline's path: the fit then keeps the Hips on it.
    pub hips_fit_weight: f64,
    /// Low-pass of how far the network's Hips are moved onto the guide's path, on a noisy
    /// source (a clean one takes the whole difference across the floor).
    pub hips_path_hz: f64,
    /// How fast a planted foot follows its motion's roll where the output keeps the
    /// network's posture (a posture cutoff under `guide_feet_posture_hz`): the network's feet
    /// pitch to and fro while they stand, and following that was the whole of its extra
    /// skating.
    pub network_roll_follow_hz: f64,
    /// The same where the output's posture is its guide's: a slower roll only bends the knees
    /// away from the baseline's.
    pub guide_roll_follow_hz: f64,
    /// The posture cutoff from which the output's feet roll as the guide's do.
    pub guide_feet_posture_hz: f64,
    /// Low-pass of the source whose feet the optimizer and the planting hold, each contact
    /// then grown back to the raw source's ends of the step (0: the source's contacts as they
    /// are, the paper's). With 1 cm of jitter it took skating from 22.3 to 4.1 cm/s.
    pub contact_hz: f64,
}

impl Default for OutputConfig {
    fn default() -> Self {
        OutputConfig {
            smooth_hz: 8.0,
            posture_hz: 12.0,
            noisy_posture_hz: 12.0,
            root: RootPath::Baseline,
            plant_feet: true,
            hips_fit_weight: 10.0,
            hips_path_hz: 6.0,
            network_roll_follow_hz: 1.0,
            guide_roll_follow_hz: 2.0,
            guide_feet_posture_hz: 6.0,
            contact_hz: 10.0,
        }
    }
}

impl OutputConfig {
    /// The posture's cutoff (Hz, 0 for none) for a guide of which `raw_share` (0 to 1) is the
    /// baseline on the source as it is: `posture_hz` and `noisy_posture_hz` blended as the
    /// guide blends the two baselines (0, the network's own posture, where either is 0).
    pub(crate) fn posture_hz_for(&self, raw_share: f64) -> f64 {
        let (clean, noisy) = (self.posture_hz, self.noisy_posture_hz);
        match raw_share {
            share if share >= 1.0 => clean,
            share if share <= 0.0 => noisy,
            _ if clean == 0.0 || noisy == 0.0 => 0.0,
            share => share * clean + (1.0 - share) * noisy,
        }
    }

    /// How fast (Hz) a held foot follows its motion's roll for a guide of which `raw_share`
    /// is the baseline on the source as it is: the network's roll where a side's posture
    /// cutoff leaves the network its posture (0, or under `guide_feet_posture_hz`), else the
    /// guide's; the two sides blended as the guide blends the two baselines.
    pub(crate) fn roll_follow_hz(&self, raw_share: f64) -> f64 {
        let side = |cutoff: f64| {
            // 0 (the network's whole posture) is under it too.
            if cutoff < self.guide_feet_posture_hz {
                self.network_roll_follow_hz
            } else {
                self.guide_roll_follow_hz
            }
        };
        let share = raw_share.clamp(0.0, 1.0);
        share * side(self.posture_hz) + (1.0 - share) * side(self.noisy_posture_hz)
    }
}

/// A whole retargeting run: the method, and every tuned value the methods read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RetargetConfig {
    /// What is done.
    pub method: Method,
    /// The cutoff (Hz at 60 fps) at which [`Method::RefinedBaseline`] low-passes the
    /// baseline's joints about its path: of 6, 12 and 20 Hz the one whose feet skated least
    /// and left the floor least abruptly.
    pub refine_hz: f64,
    /// The rule that tells a noisy source from a clean one.
    pub noise: NoiseRule,
    /// Which baseline guides the network and the refinement.
    pub guide: GuideChoice,
    /// The kinematic optimizer.
    pub optimizer: OptimizerConfig,
    /// The steps after it.
    pub output: OutputConfig,
}

impl Default for RetargetConfig {
    fn default() -> Self {
        RetargetConfig {
            method: Method::default(),
            refine_hz: 12.0,
            noise: NoiseRule::default(),
            guide: GuideChoice::default(),
            optimizer: OptimizerConfig::default(),
            output: OutputConfig::default(),
        }
    }
}

impl RetargetConfig {
    /// The preset of `method`: [`RetargetConfig::paper`] for [`Method::Paper`], else the
    /// measured defaults with that method.
    pub fn with_method(method: Method) -> RetargetConfig {
        match method {
            Method::Paper => RetargetConfig::paper(),
            method => RetargetConfig {
                method,
                ..RetargetConfig::default()
            },
        }
    }

    /// The paper's prediction phase exactly: [`Method::Paper`], L-BFGS on the latent code,
    /// lambda_b 5, lambda_t 0.5, lambda_f 5, no pose term, the network's own trajectory and
    /// root path, the source's contacts as they are, and no step after it but the IK fit.
    pub fn paper() -> RetargetConfig {
        RetargetConfig {
            method: Method::Paper,
            guide: GuideChoice::Raw,
            optimizer: OptimizerConfig {
                contact_weight: 5.0,
                pose_weight: 0.0,
                noisy_pose_weight: 0.0,
                ..OptimizerConfig::default()
            },
            output: OutputConfig {
                smooth_hz: 0.0,
                posture_hz: 0.0,
                noisy_posture_hz: 0.0,
                root: RootPath::Network,
                plant_feet: false,
                contact_hz: 0.0,
                ..OutputConfig::default()
            },
            ..RetargetConfig::default()
        }
    }

    /// A configuration from a TOML file's text: the fields it sets over the preset of its
    /// `method` ([`RetargetConfig::with_method`]), or of `method` where one is given (a
    /// command line's choice), which also wins over the file's; `unnamed` where neither names
    /// one. `file` names the file in errors. The result is
    /// [`checked`](RetargetConfig::check).
    pub fn from_toml(
        text: &str,
        file: &str,
        method: Option<Method>,
        unnamed: Method,
    ) -> Result<RetargetConfig, PipelineError> {
        let unreadable = |why: String| PipelineError::Config {
            field: file.to_string(),
            why,
        };
        let mut table: toml::Table = text
            .parse()
            .map_err(|e| unreadable(format!("is not TOML: {e}")))?;
        let method = match (method, table.get("method")) {
            (Some(method), _) => method,
            (None, Some(name)) => match name.as_str() {
                Some(name) => name.parse()?,
                None => {
                    return Err(unreadable(
                        "says `method =` something other than a name".into(),
                    ));
                }
            },
            (None, None) => unnamed,
        };
        table.insert("method".into(), toml::Value::String(method.name().into()));
        let preset = toml::Table::try_from(RetargetConfig::with_method(method))
            .map_err(|e| unreadable(e.to_string()))?;
        let merged = merged_tables(preset, table);
        let config: RetargetConfig = merged
            .try_into()
            .map_err(|e: toml::de::Error| unreadable(e.to_string()))?;
        config.check()?;
        Ok(config)
    }

    /// The configuration as a TOML file sets it: every field, what `retarget --print-config`
    /// shows.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a configuration of numbers, names and flags is TOML")
    }

    /// An error naming the first field whose value cannot be used.
    pub fn check(&self) -> Result<(), PipelineError> {
        let bad = |field: &str, why: String| {
            Err(PipelineError::Config {
                field: field.into(),
                why,
            })
        };
        let o = &self.optimizer;
        for (field, weight) in [
            ("optimizer.bone_weight", o.bone_weight),
            ("optimizer.trajectory_weight", o.trajectory_weight),
            ("optimizer.contact_weight", o.contact_weight),
            ("optimizer.pose_weight", o.pose_weight),
            ("optimizer.noisy_pose_weight", o.noisy_pose_weight),
            ("output.hips_fit_weight", self.output.hips_fit_weight),
        ] {
            if !(weight >= 0.0 && weight.is_finite()) {
                return bad(
                    field,
                    format!("must be a weight of 0 or more; got {weight}"),
                );
            }
        }
        let p = &self.output;
        for (field, hz) in [
            ("refine_hz", self.refine_hz),
            ("output.smooth_hz", p.smooth_hz),
            ("output.posture_hz", p.posture_hz),
            ("output.noisy_posture_hz", p.noisy_posture_hz),
            ("output.hips_path_hz", p.hips_path_hz),
            ("output.network_roll_follow_hz", p.network_roll_follow_hz),
            ("output.guide_roll_follow_hz", p.guide_roll_follow_hz),
            ("output.guide_feet_posture_hz", p.guide_feet_posture_hz),
            ("output.contact_hz", p.contact_hz),
        ] {
            check_cutoff(field, hz)?;
        }
        // Checked as a cutoff above: 0 or more, under 30, not NaN.
        if p.hips_path_hz <= 0.0 {
            return bad(
                "output.hips_path_hz",
                format!("must be above 0; got {}", p.hips_path_hz),
            );
        }
        let n = &self.noise;
        for (field, [low, high]) in [
            ("noise.white_noise_cm", n.white_noise_cm),
            ("noise.band_noise_cm", n.band_noise_cm),
        ] {
            if !(low >= 0.0 && high > low && high.is_finite()) {
                return bad(
                    field,
                    format!(
                        "must be two sizes in cm, the second above the first; got [{low}, {high}]"
                    ),
                );
            }
        }
        let [low, high] = n.band_hz;
        if !(low > 0.0 && high > low && high < 30.0) {
            return bad(
                "noise.band_hz",
                format!(
                    "must be two cutoffs in Hz under 30, the second above the first; got [{low}, {high}]"
                ),
            );
        }
        if self.method == Method::RefinedBaseline && self.refine_hz == 0.0 {
            return bad(
                "refine_hz",
                "the refined baseline needs a cutoff above 0".into(),
            );
        }
        Ok(())
    }

    /// The optimizer's options for a guide of which `raw_share` (0 to 1) is the baseline on
    /// the source as it is: the pose weight blends `pose_weight` and `noisy_pose_weight` as the
    /// guide blends the two baselines.
    pub(crate) fn optimize_options(&self, raw_share: f64) -> OptimizeOptions {
        let o = &self.optimizer;
        OptimizeOptions {
            solver: match o.solver {
                SolverChoice::Lbfgs => Solver::Lbfgs { memory: 10 },
                SolverChoice::Adam => Solver::Adam {
                    learning_rate: 0.01,
                },
                SolverChoice::Cg => Solver::ConjugateGradient,
                SolverChoice::SteepestDescent => Solver::SteepestDescent,
            },
            max_iterations: o.iterations,
            weights: ObjectiveWeights {
                bones: o.bone_weight,
                trajectory: o.trajectory_weight,
                pose: raw_share * o.pose_weight + (1.0 - raw_share) * o.noisy_pose_weight,
                contacts: o.contact_weight,
            },
            init: if o.project_back {
                LatentInit::ProjectBack
            } else {
                LatentInit::Forward
            },
            trajectory: if o.source_trajectory {
                TrajectoryReference::Source
            } else if self.output.root == RootPath::Baseline {
                // The guide's path is the one the answer will travel.
                TrajectoryReference::Guide
            } else {
                TrajectoryReference::Prediction
            },
            ..OptimizeOptions::default()
        }
    }
}

/// `over` laid on `base`: tables merged key by key, any other value replaced.
fn merged_tables(mut base: toml::Table, over: toml::Table) -> toml::Table {
    for (key, value) in over {
        let merged = match (base.remove(&key), value) {
            (Some(toml::Value::Table(inner)), toml::Value::Table(given)) => {
                toml::Value::Table(merged_tables(inner, given))
            }
            (_, given) => given,
        };
        base.insert(key, merged);
    }
    base
}

/// A low-pass cutoff's value: 0 (off) or a cutoff under 30 Hz, half of 60 fps, the rate every
/// filter of the pipeline runs at. `field` names it in the error.
pub fn check_cutoff(field: &str, hz: f64) -> Result<(), PipelineError> {
    if !(0.0..30.0).contains(&hz) {
        return Err(PipelineError::Config {
            field: field.into(),
            why: format!("must be 0 (off) or a cutoff under 30 Hz (half of 60 fps); got {hz}"),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same number, to the bit.
    fn same(a: f64, b: f64) {
        assert_eq!(a.to_bits(), b.to_bits(), "{a} against {b}");
    }

    #[test]
    fn the_defaults_and_the_paper_survive_toml_and_a_partial_file_keeps_the_rest() {
        for config in [RetargetConfig::default(), RetargetConfig::paper()] {
            let text = toml::to_string(&config).unwrap();
            let back: RetargetConfig = toml::from_str(&text).unwrap();
            assert_eq!(back, config, "{text}");
            config.check().unwrap();
        }
        let partial: RetargetConfig =
            toml::from_str("method = \"refined-baseline\"\n[output]\nposture_hz = 2.0\n").unwrap();
        assert_eq!(partial.method, Method::RefinedBaseline);
        same(partial.output.posture_hz, 2.0);
        same(partial.output.smooth_hz, OutputConfig::default().smooth_hz);
        // A misspelt field is an error, not a silent default.
        let misspelt = toml::from_str::<RetargetConfig>("[output]\nposture = 2.0\n");
        assert!(misspelt.unwrap_err().to_string().contains("posture"));
    }

    #[test]
    fn the_paper_preset_is_the_papers_objective_with_no_steps_after_it() {
        let paper = RetargetConfig::paper();
        let options = paper.optimize_options(1.0);
        same(options.weights.bones, 5.0);
        same(options.weights.trajectory, 0.5);
        same(options.weights.contacts, 5.0);
        same(options.weights.pose, 0.0);
        assert_eq!(options.trajectory, TrajectoryReference::Prediction);
        assert_eq!(options.solver, Solver::Lbfgs { memory: 10 });
        assert_eq!(options.init, LatentInit::Forward);
        let steps = &paper.output;
        assert!(!steps.plant_feet);
        assert_eq!(steps.root, RootPath::Network);
        for hz in [steps.smooth_hz, steps.posture_hz, steps.contact_hz] {
            same(hz, 0.0);
        }
    }

    #[test]
    fn a_file_sets_fields_over_its_methods_preset_and_the_command_line_wins() {
        // Over the paper's preset: its contact weight kept, one field changed.
        let text = "method = \"paper\"\n[optimizer]\niterations = 7\n";
        let config = RetargetConfig::from_toml(text, "run.toml", None, Method::default()).unwrap();
        let mut expected = RetargetConfig::paper();
        expected.optimizer.iterations = 7;
        assert_eq!(config, expected);
        // The command line's method wins, with its own preset under the file's fields.
        let guided = RetargetConfig::from_toml(
            text,
            "run.toml",
            Some(Method::NetworkGuided),
            Method::Baseline,
        );
        let mut expected = RetargetConfig::with_method(Method::NetworkGuided);
        expected.optimizer.iterations = 7;
        assert_eq!(guided.unwrap(), expected);
        // A file that names no method takes the caller's fallback, and its preset.
        let plain = "[optimizer]\niterations = 7\n";
        let unnamed = RetargetConfig::from_toml(plain, "run.toml", None, Method::Paper).unwrap();
        let mut paper = RetargetConfig::paper();
        paper.optimizer.iterations = 7;
        assert_eq!(unnamed, paper);
        // What a run prints reads back as the same run.
        let printed = expected.to_toml();
        assert_eq!(
            RetargetConfig::from_toml(&printed, "printed", None, Method::default()).unwrap(),
            expected
        );
        // Errors name the file or the field.
        let error = RetargetConfig::from_toml("[output\n", "run.toml", None, Method::default())
            .unwrap_err();
        assert!(error.to_string().starts_with("run.toml"), "{error}");
        let error =
            RetargetConfig::from_toml("[output]\nsmooth_hz = 40.0\n", "f", None, Method::default());
        assert!(error.unwrap_err().to_string().contains("output.smooth_hz"));
        let error = RetargetConfig::from_toml("method = \"fast\"\n", "f", None, Method::default());
        assert!(error.unwrap_err().to_string().contains("no method `fast`"));
    }

    #[test]
    fn a_bad_value_names_its_field() {
        let mut config = RetargetConfig::default();
        config.output.posture_hz = 30.0;
        let error = config.check().unwrap_err().to_string();
        assert!(error.contains("output.posture_hz"), "{error}");
        let mut config = RetargetConfig::default();
        config.optimizer.pose_weight = -1.0;
        let error = config.check().unwrap_err().to_string();
        assert!(error.contains("optimizer.pose_weight"), "{error}");
        assert!("paper".parse::<Method>().is_ok());
        let unknown = "model".parse::<Method>().unwrap_err().to_string();
        assert!(unknown.contains("network-guided"), "{unknown}");
    }
}
