//! The method flags that `retarget`, `eval` and `demo` share, turned into the pipeline's
//! configuration ([`mocap_pipeline::RetargetConfig`]) and loaded files.

use std::path::PathBuf;

use anyhow::Context;
use clap::builder::{PossibleValuesParser, TypedValueParser};
use mocap_nn::Denoiser;
use mocap_pipeline::{Method, Progress, RetargetConfig, TrainedModel, load_denoiser};

/// `--method`'s parser: the library's names.
fn method_parser() -> impl TypedValueParser<Value = Method> {
    PossibleValuesParser::new(Method::ALL.map(Method::name))
        .map(|name| name.parse::<Method>().expect("one of the names offered"))
}

/// The method and what it needs.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct MethodArgs {
    /// How to retarget (default: network-guided with --model, denoised-baseline with
    /// --denoiser alone, else baseline; or the --config file's).
    #[arg(long, value_parser = method_parser())]
    pub(crate) method: Option<Method>,
    /// A trained network (`train`'s checkpoint), for the paper and network-guided methods.
    #[arg(long, value_name = "CHECKPOINT")]
    pub(crate) model: Option<PathBuf>,
    /// A learned denoiser (`train-denoiser`): the denoised baseline's, and what cleans a noisy
    /// source's guide.
    #[arg(long, value_name = "DENOISER")]
    pub(crate) denoiser: Option<PathBuf>,
    /// A TOML file of any configuration fields (`--print-config` shows them all); the fields
    /// it leaves out keep the method's preset.
    #[arg(long, value_name = "FILE.toml")]
    pub(crate) config: Option<PathBuf>,
    /// Iterations of the kinematic optimizer per window (the config's
    /// `optimizer.iterations`; 0: the network's answer as it is).
    #[arg(long, hide_short_help = true)]
    pub(crate) iterations: Option<u64>,
}

/// The configuration, the model and the denoiser a run uses.
#[derive(Debug)]
pub(crate) struct Loaded {
    pub(crate) config: RetargetConfig,
    pub(crate) model: Option<TrainedModel>,
    pub(crate) denoiser: Option<Denoiser<f32>>,
    pub(crate) model_path: Option<PathBuf>,
}

impl MethodArgs {
    /// Reads the config file, the model and the denoiser, and checks that the method has
    /// what it needs.
    pub(crate) fn load(&self) -> anyhow::Result<Loaded> {
        let loaded = self.load_without_model()?;
        let model = self.model.as_deref().map(TrainedModel::load).transpose()?;
        let method = loaded.config.method;
        if method.needs_model() && model.is_none() {
            anyhow::bail!("--method {method} needs --model (a `train` checkpoint)");
        }
        Ok(Loaded { model, ..loaded })
    }

    /// [`MethodArgs::load`] but for the model, which the caller has its own way to get.
    pub(crate) fn load_without_model(&self) -> anyhow::Result<Loaded> {
        let config = self.config()?;
        let denoiser = self.denoiser.as_deref().map(load_denoiser).transpose()?;
        let method = config.method;
        if method == Method::DenoisedBaseline && denoiser.is_none() {
            anyhow::bail!("--method {method} needs --denoiser (a `train-denoiser` file)");
        }
        Ok(Loaded {
            config,
            model: None,
            denoiser,
            model_path: self.model.clone(),
        })
    }

    /// The configuration the flags and the config file make, checked; no file but the
    /// config is read.
    pub(crate) fn config(&self) -> anyhow::Result<RetargetConfig> {
        let implied = match (&self.model, &self.denoiser) {
            (Some(_), _) => Method::NetworkGuided,
            (None, Some(_)) => Method::DenoisedBaseline,
            (None, None) => Method::Baseline,
        };
        let mut config = match &self.config {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("cannot read {}", path.display()))?;
                // The flag's method, else the file's, else the one the other flags imply.
                RetargetConfig::from_toml(&text, &path.display().to_string(), self.method, implied)?
            }
            None => RetargetConfig::with_method(self.method.unwrap_or(implied)),
        };
        if let Some(iterations) = self.iterations {
            config.optimizer.iterations = iterations;
        }
        config.check()?;
        Ok(config)
    }
}

/// A progress bar over the optimizer's windows on stderr (hidden when `show` is false or
/// stderr is not a terminal), and the callback the pipeline reports to.
pub(crate) fn window_bar(show: bool) -> (indicatif::ProgressBar, impl Fn(Progress) + Sync) {
    let bar = if show {
        indicatif::ProgressBar::new(0)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "optimizing [{bar:30}] {pos}/{len} windows, {elapsed_precise}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let handle = bar.clone();
    (bar, move |p: Progress| {
        handle.set_length(p.total as u64);
        handle.set_position(p.done as u64);
    })
}
