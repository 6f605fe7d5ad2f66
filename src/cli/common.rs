//! What several commands share: the rig, motion and output options, loading the rig, opening
//! the cameras, and turning an outcome into an exit status.

use rigtrack::capture::FrameSource;
use rigtrack::Error;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The rig a command works on.
#[derive(clap::Args, Clone, Default)]
pub struct RigArg {
    /// Rig file (TOML); the embedded default rig when omitted.
    #[arg(long)]
    pub rig: Option<PathBuf>,
}

/// Which motion a simulated rig performs.
#[derive(clap::Args, Clone)]
pub struct MotionArgs {
    /// BVH motion file (default: the built-in procedural walk).
    #[arg(long)]
    pub motion: Option<PathBuf>,
    /// Play a cyclic clip N times, each repetition continuing from the last.
    #[arg(long = "loop", default_value_t = 1)]
    pub loops: usize,
    /// Keep the BVH's own coordinates instead of centring it in the capture volume.
    #[arg(long)]
    pub keep_coordinates: bool,
    /// Seconds of procedural walk to generate.
    #[arg(long, default_value_t = 20.0)]
    pub duration: f64,
}

impl Default for MotionArgs {
    /// The built-in walk for 20 s, as the command line's defaults give it.
    fn default() -> Self {
        MotionArgs {
            motion: None,
            loops: 1,
            keep_coordinates: false,
            duration: 20.0,
        }
    }
}

/// Where poses go.
#[derive(clap::Args, Clone, Default)]
pub struct OutputArgs {
    /// Where poses go: serial:PATH@BAUD, jsonl:PATH, vmc:HOST:PORT (VMC over UDP), ros2:NAMESPACE (ROS 2 over DDS), stdout or none; give it several times
    /// for several outputs at once (default: the rig's `[[output]]` entries).
    #[arg(long)]
    pub output: Vec<String>,
}

impl OutputArgs {
    /// The outputs asked for (paths relative to the working directory), or `None` for the
    /// rig's own; serial links are checked against the rig's pose rate.
    pub fn sinks(
        &self,
        rig: &rig_config::Rig,
    ) -> Result<Option<Vec<rig_config::OutputSink>>, Error> {
        if self.output.is_empty() {
            return Ok(None);
        }
        let sinks = self
            .output
            .iter()
            .map(|spec| {
                let sink = rig_config::parse_output_sink(spec, Path::new("."))
                    .map_err(|m| Error::Unsupported(format!("--output {spec}: {m}")))?;
                if let rig_config::OutputSink::Serial { baud, .. } = &sink {
                    rig_config::check_link_budget(*baud, rig.max_fps())
                        .map_err(|m| Error::Unsupported(format!("--output {spec}: {m}")))?;
                }
                Ok(sink)
            })
            .collect::<Result<Vec<_>, Error>>()?;
        Ok(Some(sinks))
    }
}

/// Prints an error and maps the outcome to an exit status.
pub fn report(result: Result<(), Error>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

/// A loaded rig: its TOML text, its name for messages and the validated rig.
pub struct LoadedRig {
    /// The rig file's text (the embedded default's when no file was given).
    pub text: String,
    /// The file's path, or the default rig's name.
    pub name: String,
    /// The validated rig.
    pub rig: rig_config::Rig,
}

impl RigArg {
    /// Reads and validates the rig file (the embedded default when none was given).
    pub fn load(&self) -> Result<LoadedRig, Error> {
        match &self.rig {
            None => Ok(LoadedRig {
                text: rig_config::DEFAULT_RIG_TOML.to_string(),
                name: rig_config::DEFAULT_RIG_NAME.to_string(),
                rig: rig_config::default_rig()?,
            }),
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
                let rig = rig_config::load_rig(p)?;
                Ok(LoadedRig {
                    text,
                    name: p.display().to_string(),
                    rig,
                })
            }
        }
    }
}

/// Opens every camera of `rig`; simulated cameras render the chosen motion.
pub fn open_sources(
    rig: &rig_config::Rig,
    args: &MotionArgs,
) -> Result<Vec<Box<dyn FrameSource>>, Error> {
    let world = if rig
        .cameras
        .iter()
        .any(|c| c.source == rig_config::CameraSource::Sim)
    {
        let motion = choose_motion(rig, args)?;
        Some(std::sync::Arc::new(rigtrack::capture::sim::SimWorld::new(
            rig, &motion,
        )?))
    } else {
        None
    };
    rigtrack::capture::open_rig_sources(rig, world.as_ref())
}

/// The motion `args` asks for, placed in `rig`'s capture volume (a warning when it does not fit).
pub fn choose_motion(
    rig: &rig_config::Rig,
    args: &MotionArgs,
) -> Result<rigtrack::motion::Motion, Error> {
    let choice = rigtrack::motion::select::MotionChoice {
        file: args.motion.as_deref(),
        loops: args.loops,
        keep_coordinates: args.keep_coordinates,
        duration: args.duration,
    };
    let (motion, placement) = rigtrack::motion::select::rig_motion(rig, &choice)?;
    if let Some(w) = placement.warning {
        eprintln!("warning: {w}");
    }
    Ok(motion)
}

/// Ctrl-C or SIGTERM sets `stop` (the loop ends at the next frame set, flushes its output and
/// releases the devices); a second one ends the process at once.
pub fn stop_on_signals(stop: &std::sync::Arc<std::sync::atomic::AtomicBool>) -> Result<(), Error> {
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(signal, 130, stop.clone())
            .and_then(|_| signal_hook::flag::register(signal, stop.clone()))
            .map_err(|e| Error::io("signal handler", e))?;
    }
    Ok(())
}

/// `TARGET=WEIGHT,...`: names from [`rig_config::BUILD_TARGETS`], weights within 0 ... 1.
pub fn parse_build(text: &str) -> Result<Vec<(String, f64)>, String> {
    text.split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|item| {
            let (name, weight) = item
                .split_once('=')
                .ok_or_else(|| format!("{item:?}: expected TARGET=WEIGHT"))?;
            let name = name.trim();
            if !rig_config::BUILD_TARGETS.contains(&name) {
                return Err(format!(
                    "unknown build target {name:?}; the targets are: {}",
                    rig_config::BUILD_TARGETS.join(", ")
                ));
            }
            let weight: f64 = weight
                .trim()
                .parse()
                .ok()
                .filter(|w: &f64| (0.0..=1.0).contains(w))
                .ok_or_else(|| format!("{item:?}: the weight must be a number within 0 ... 1"))?;
            Ok((name.to_string(), weight))
        })
        .collect()
}

/// The simulated subject a command's `--subject` and `--build` ask for.
#[derive(clap::Args, Clone, Default)]
pub struct SubjectArgs {
    /// The simulated subject: mesh (the MakeHuman body) or primitives (the tracker's own
    /// shapes, perturbed) (default: the rig's `sim.subject.model`).
    #[arg(long, value_parser = ["mesh", "primitives"])]
    pub subject: Option<String>,
    /// The mesh subject's build, comma separated TARGET=WEIGHT (weights 0 ... 1; default:
    /// the rig's `sim.subject.build`), for example caucasian-female-young=1.
    #[arg(long)]
    pub build: Option<String>,
}

impl SubjectArgs {
    /// The model asked for, if any.
    pub fn model(&self) -> Option<rig_config::SubjectModel> {
        self.subject.as_deref().map(|s| match s {
            "primitives" => rig_config::SubjectModel::Primitives,
            _ => rig_config::SubjectModel::Mesh,
        })
    }

    /// The build asked for, if any (a usage error names what is wrong).
    pub fn build(&self) -> Result<Option<Vec<(String, f64)>>, Error> {
        self.build
            .as_deref()
            .map(parse_build)
            .transpose()
            .map_err(|e| Error::Unsupported(format!("--build: {e}")))
    }

    /// `rig` with the subject asked for.
    pub fn apply(&self, rig: &mut rig_config::Rig) -> Result<(), Error> {
        if let Some(model) = self.model() {
            rig.sim.subject.model = model;
        }
        if let Some(build) = self.build()? {
            rig.sim.subject.build = build;
        }
        Ok(())
    }
}
