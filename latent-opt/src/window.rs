//! The whole prediction for one window, and for clips of any length by overlapping windows.

use mocap_nn::{FeatureStats, Model, Scalar, Tape};
use mocap_skeleton::{
    Body, FEATURE_COUNT, FeatureFrame, Ratios, VELOCITY_X, VELOCITY_Z, YAW_VELOCITY,
};
use ndarray::{ArrayD, IxDyn};
use rayon::prelude::*;

use crate::objective::{KinematicObjective, root_velocities};
use crate::optimize::{
    LatentInit, OptimizeError, OptimizeOptions, Report, TrajectoryReference, optimize_latent,
};
use crate::problem::LatentProblem;

/// One window's prediction.
#[derive(Debug, Clone)]
pub struct WindowResult {
    /// The network's first answer Ỹ (de-standardized features).
    pub first: Vec<FeatureFrame>,
    /// After the kinematic optimization.
    pub optimized: Vec<FeatureFrame>,
    /// What the optimizer did.
    pub report: Report,
}

fn standardized<T: Scalar>(frames: &[FeatureFrame], mean: &[f32], std: &[f32]) -> ArrayD<T> {
    let values = frames
        .iter()
        .flat_map(|f| {
            (0..FEATURE_COUNT)
                .map(move |c| T::from_f64((f[c] - f64::from(mean[c])) / f64::from(std[c])))
        })
        .collect();
    ArrayD::from_shape_vec(IxDyn(&[1, frames.len(), FEATURE_COUNT]), values).expect("size")
}

/// What a window or a clip is retargeted from, frame by frame.
#[derive(Debug, Clone, Copy)]
pub struct Inputs<'a> {
    /// The source's features on the reference body (as the dataset's X, not standardized).
    pub source: &'a [FeatureFrame],
    /// The source's foot contacts (left heel, left toe, right heel, right toe).
    pub contacts: &'a [[bool; 4]],
    /// Another answer for the target body, as features: the IK baseline's, say. The pose term
    /// ([`crate::ObjectiveWeights::pose`]) stays near its pose, and
    /// [`TrajectoryReference::Guide`] follows its path. None: neither (the paper).
    pub guide: Option<&'a [FeatureFrame]>,
}

impl<'a> Inputs<'a> {
    /// A source and its contacts, with no guide.
    pub fn new(source: &'a [FeatureFrame], contacts: &'a [[bool; 4]]) -> Self {
        Inputs {
            source,
            contacts,
            guide: None,
        }
    }

    /// The same with `guide`.
    pub fn with_guide(self, guide: &'a [FeatureFrame]) -> Self {
        Inputs {
            guide: Some(guide),
            ..self
        }
    }

    fn check(&self, frames: usize) -> Result<(), OptimizeError> {
        let guide = self.guide.map_or(frames, <[FeatureFrame]>::len);
        if self.contacts.len() != frames || guide != frames {
            return Err(OptimizeError(format!(
                "{frames} frames, {} contact rows and {guide} frames of the guide",
                self.contacts.len()
            )));
        }
        Ok(())
    }
}

/// Retargets one window of `inputs` to the body of `ratios`.
pub fn retarget_window<T: Scalar>(
    model: &Model<T>,
    stats: &FeatureStats,
    inputs: Inputs<'_>,
    ratios: &Ratios,
    options: &OptimizeOptions,
) -> Result<WindowResult, OptimizeError> {
    let frames = model.config.frames;
    if inputs.source.len() != frames {
        return Err(OptimizeError(format!(
            "a window is {frames} frames; got {}",
            inputs.source.len()
        )));
    }
    inputs.check(frames)?;
    let Inputs {
        source,
        contacts,
        guide,
    } = inputs;
    let z = ArrayD::from_shape_vec(
        IxDyn(&[1, 5]),
        ratios.iter().map(|&r| T::from_f64(r)).collect(),
    )
    .expect("5 ratios");
    let encode = |x: ArrayD<T>| {
        let mut tape = Tape::new();
        let vars = model.record(&mut tape, false);
        let (xv, zv) = (tape.input(x, false), tape.input(z.clone(), false));
        let latent = model.encode(&mut tape, &vars, xv, zv);
        tape.value(latent)
            .iter()
            .map(|&v| Scalar::to_f64(v))
            .collect::<Vec<f64>>()
    };
    let forward_latent = encode(standardized(source, &stats.x_mean, &stats.x_std));
    // Following the guide's trajectory, the feet travel its path too.
    let guide_path: Option<Vec<[f64; 3]>> = match (options.trajectory, guide) {
        (TrajectoryReference::Guide, Some(guide)) => Some(root_velocities(guide).collect()),
        _ => None,
    };
    let objective = KinematicObjective {
        bone_lengths: *Body::reference().scaled(ratios).lengths(),
        contacts: contacts.to_vec(),
        reference_velocities: Vec::new(),
        reference_pose: guide.map(<[FeatureFrame]>::to_vec).unwrap_or_default(),
        path: guide_path.clone().unwrap_or_default(),
        weights: options.weights,
    };
    let mut problem = LatentProblem::new(model, objective, &stats.y_mean, &stats.y_std);
    let first = problem.decode(&forward_latent);
    let initial = match options.init {
        LatentInit::Forward => forward_latent,
        LatentInit::ProjectBack => encode(standardized(&first, &stats.x_mean, &stats.x_std)),
    };
    let reference_velocities = match (guide_path, options.trajectory) {
        (Some(path), _) => path,
        (None, TrajectoryReference::Prediction | TrajectoryReference::Guide) => {
            root_velocities(&first).collect()
        }
        (None, TrajectoryReference::Source) => {
            let legs = 0.5 * (ratios[2] + ratios[3]);
            source
                .iter()
                .map(|f| [legs * f[VELOCITY_X], legs * f[VELOCITY_Z], f[YAW_VELOCITY]])
                .collect()
        }
    };
    problem.set_reference_velocities(reference_velocities);
    let (best, report) = optimize_latent(&problem, initial, options)?;
    Ok(WindowResult {
        optimized: problem.decode(&best),
        first,
        report,
    })
}

/// A clip's prediction, windows blended.
#[derive(Debug, Clone)]
pub struct ClipResult {
    /// The network's first answer over the clip.
    pub first: Vec<FeatureFrame>,
    /// After optimization, over the clip.
    pub optimized: Vec<FeatureFrame>,
    /// The windows' first frames.
    pub window_starts: Vec<usize>,
    /// One report per window.
    pub reports: Vec<Report>,
}

/// Window starts covering `frames` frames: every half window, the last aligned to the end.
pub fn window_starts(frames: usize, window: usize) -> Vec<usize> {
    if frames <= window {
        return vec![0];
    }
    let stride = (window / 2).max(1);
    let mut starts: Vec<usize> = (0..)
        .map(|k| k * stride)
        .take_while(|&s| s + window < frames)
        .collect();
    starts.push(frames - window);
    starts.dedup();
    starts
}

/// The blending weight of a window's frame `t`: sin², so that windows half a window apart
/// add up to one and each fades in and out smoothly; never exactly zero.
fn blend_weight(t: usize, window: usize) -> f64 {
    (std::f64::consts::PI * (t as f64 + 0.5) / window as f64)
        .sin()
        .powi(2)
}

/// Retargets a clip of any length: overlapping windows (every half window) retargeted and
/// optimized in parallel, then cross-faded in feature space (positions relative to the root
/// and velocities), so that the motion rebuilt from the result has no seam. A clip shorter
/// than a window is padded with its last pose, standing still, and cut back.
pub fn retarget_clip<T: Scalar>(
    model: &Model<T>,
    stats: &FeatureStats,
    inputs: Inputs<'_>,
    ratios: &Ratios,
    options: &OptimizeOptions,
    on_window_done: &(dyn Fn() + Sync),
) -> Result<ClipResult, OptimizeError> {
    let (frames, window) = (inputs.source.len(), model.config.frames);
    if frames == 0 {
        return Err(OptimizeError("a clip of no frames".into()));
    }
    inputs.check(frames)?;
    let padded = standing_to(inputs.source, window);
    let padded_contacts = padded_with_last(inputs.contacts, window);
    let padded_guide = inputs.guide.map(|guide| standing_to(guide, window));
    let starts = window_starts(padded.len(), window);
    let results: Vec<WindowResult> = starts
        .par_iter()
        .map(|&s| {
            let mut inputs = Inputs::new(&padded[s..s + window], &padded_contacts[s..s + window]);
            if let Some(guide) = &padded_guide {
                inputs = inputs.with_guide(&guide[s..s + window]);
            }
            let result = retarget_window(model, stats, inputs, ratios, options);
            on_window_done();
            result
        })
        .collect::<Result<_, _>>()?;
    let blend = |pick: fn(&WindowResult) -> &Vec<FeatureFrame>| {
        let mut sum = vec![[0.0; FEATURE_COUNT]; padded.len()];
        let mut weight = vec![0.0; padded.len()];
        for (&s, result) in starts.iter().zip(&results) {
            for (t, f) in pick(result).iter().enumerate() {
                let w = blend_weight(t, window);
                weight[s + t] += w;
                for c in 0..FEATURE_COUNT {
                    sum[s + t][c] += w * f[c];
                }
            }
        }
        sum.into_iter()
            .zip(weight)
            .take(frames)
            .map(|(f, w)| f.map(|v| v / w))
            .collect::<Vec<FeatureFrame>>()
    };
    Ok(ClipResult {
        first: blend(|r| &r.first),
        optimized: blend(|r| &r.optimized),
        window_starts: starts,
        reports: results.into_iter().map(|r| r.report).collect(),
    })
}

/// `rows` with its last row repeated up to `len` rows.
fn padded_with_last<R: Copy>(rows: &[R], len: usize) -> Vec<R> {
    let mut padded = rows.to_vec();
    let last = *rows.last().expect("not empty");
    padded.resize(len.max(rows.len()), last);
    padded
}

/// `frames` with its last pose held, standing still (no velocities), up to `len` frames.
fn standing_to(frames: &[FeatureFrame], len: usize) -> Vec<FeatureFrame> {
    let mut still = *frames.last().expect("not empty");
    still[VELOCITY_X] = 0.0;
    still[VELOCITY_Z] = 0.0;
    still[YAW_VELOCITY] = 0.0;
    let mut padded = frames.to_vec();
    padded.resize(len.max(frames.len()), still);
    padded
}
