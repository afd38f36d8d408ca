//! Command-line interface: `clustray render | bench | gen-scene`.
//!
//! Exit status: 0 success, 1 failure while working (bad scene, I/O), 2 bad parameters
//! (rejected before any work starts).

mod bench;
mod distribute;
mod gen_scene;
#[cfg(feature = "mpi")]
mod mpi;
mod output;
mod plot;
mod render;
mod scene_flags;

use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand};
use clustray::cluster::ClusterParams;

/// The cluster-shape knobs of `render` and `bench`: each replaces that value of the backend's
/// default shape (`ClusterParams::default`).
#[derive(Args, Debug)]
pub struct ClusterKnobs {
    /// Direction-cell width epsilon in degrees, (0, 90] [default: 45].
    #[arg(long)]
    pub cluster_angle: Option<f32>,
    /// Origin grid cells per axis, 0 = derive from the ray count (about 64 rays per cell)
    /// [default: 8].
    #[arg(long)]
    pub cluster_cells: Option<u32>,
    /// Largest cluster; larger ones are split [default: 4096].
    #[arg(long)]
    pub max_cluster: Option<u32>,
}

impl ClusterKnobs {
    /// `base` with the knobs given replacing its values.
    pub fn over(&self, base: ClusterParams) -> ClusterParams {
        base.with(self.cluster_angle, self.cluster_cells, self.max_cluster)
    }
}

/// clustray: a CPU ray-stream tracer that traces secondary rays cluster by cluster.
#[derive(Parser, Debug)]
#[command(name = "clustray", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render a scene to PNG (and optionally a multi-layer EXR).
    Render(render::RenderArgs),
    /// Benchmark ray orders and tracing paths on a scene's secondary rays.
    Bench(bench::BenchArgs),
    /// Write a deterministic scene of exactly N triangles (OBJ + MTL + camera sidecar).
    GenScene(gen_scene::GenSceneArgs),
}

/// An error with the process exit status it maps to.
pub struct CliError {
    /// 1 = failure while working, 2 = bad parameter.
    pub status: i32,
    /// One-line message.
    pub message: String,
}

impl CliError {
    /// A bad parameter (exit status 2).
    pub fn usage(message: impl Into<String>) -> CliError {
        CliError {
            status: 2,
            message: message.into(),
        }
    }

    /// A failure while working (exit status 1).
    pub fn failed(message: impl Into<String>) -> CliError {
        CliError {
            status: 1,
            message: message.into(),
        }
    }

    /// A bad setting, named by its command-line flag (exit status 2).
    pub fn setting(e: clustray::SettingError) -> CliError {
        CliError::usage(e.message_with(flag_of(e.setting)))
    }

    /// A library error: bad settings and requests too large for the memory are usage errors
    /// (found before any work), the rest failures.
    pub fn from_lib(e: clustray::Error) -> CliError {
        match e {
            clustray::Error::Setting(s) => CliError::setting(s),
            clustray::Error::Memory(m) => CliError::usage(m),
            other => CliError::failed(other.to_string()),
        }
    }
}

/// The command-line flag that gives a library setting.
fn flag_of(setting: &str) -> &str {
    match setting {
        "width" => "--width",
        "height" => "--height",
        "spp" => "--spp",
        "max_depth" => "--max-depth",
        "max_paths" => "--max-paths",
        "photons" => "--photons",
        "photon_radius" => "--photon-radius",
        "cluster_angle" => "--cluster-angle",
        "cluster_cells" => "--cluster-cells",
        "embree_mode" => "--embree-mode",
        "max_cluster" => "--max-cluster",
        "min_cluster" => "minimum cluster size",
        other => other,
    }
}

/// Runs the CLI and returns the exit status.
pub fn main() -> i32 {
    // Under an MPI launcher every rank runs this; MPI lives until the end of `main`.
    #[cfg(feature = "mpi")]
    let _mpi = match mpi::start() {
        Ok(session) => session,
        Err(e) => {
            eprintln!("clustray: error: {e}");
            return 1;
        }
    };
    // `--version` names the Embree clustray is linked with too (3 or 4, found at build time).
    let version: &'static str = Box::leak(
        format!(
            "{} (Embree {})",
            env!("CARGO_PKG_VERSION"),
            clustray::embree::EMBREE_VERSION
        )
        .into_boxed_str(),
    );
    let parsed = Cli::command()
        .version(version)
        .try_get_matches()
        .and_then(|m| Cli::from_arg_matches(&m));
    let cli = match parsed {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            // Every rank parses the same command line: one of them says what is wrong.
            if distribute::is_root() {
                let _ = e.print();
            }
            return code;
        }
    };
    // A bad `CLUSTRAY_ISA` is a bad parameter, reported before any work: an unknown name by
    // one rank (every rank has it), one this CPU lacks by each rank that lacks it (the ranks'
    // CPUs may differ; unset, each runs its best, and every path renders the same image).
    if !matches!(cli.command, Command::GenScene(_)) {
        if let Err(e) = clustray::bvh::Isa::from_env() {
            if distribute::is_root() || matches!(e, clustray::bvh::IsaError::Unavailable(..)) {
                eprintln!("clustray: error: {e}");
            }
            return 2;
        }
    }
    let result = run(cli.command);
    #[cfg(feature = "mpi")]
    if mpi::shared() {
        return mpi::settle(result);
    }
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("clustray: error: {}", e.message);
            e.status
        }
    }
}

fn run(command: Command) -> Result<(), CliError> {
    match command {
        #[cfg(feature = "mpi")]
        Command::Render(args) if mpi::shared() && mpi::rank() != 0 => {
            let mut args = args;
            args.quiet = true;
            if args.mpi.broadcast_scene {
                mpi::render::broadcast_worker(args)
            } else {
                render::run(args)
            }
        }
        #[cfg(feature = "mpi")]
        Command::Bench(args) if mpi::shared() => {
            mpi::bench::check_args(&args)?;
            let mut args = args;
            args.quiet |= mpi::rank() != 0;
            bench::run_cli(args)
        }
        #[cfg(feature = "mpi")]
        Command::GenScene(_) if mpi::rank() != 0 => Ok(()),
        Command::Render(args) => render::run(args),
        Command::Bench(args) => bench::run_cli(args),
        Command::GenScene(args) => gen_scene::run(args),
    }
}
