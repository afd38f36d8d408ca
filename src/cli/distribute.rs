//! Where `render` and `bench` meet the ranks of an MPI job (`--features mpi`, see `cli::mpi`).
//! Without the feature, or with one rank, these are the one-process paths.

use super::render::RenderArgs;
use super::CliError;
use clustray::backend::Backend;
use clustray::bench::{BenchReport, Workload};
use clustray::render::{Control, Film, RenderSettings, RenderStats};
use clustray::scene::Scene;
use clustray::sky::SkySpec;

/// True on the process that prints warnings, progress and results and writes files: rank 0,
/// or the only process.
pub fn is_root() -> bool {
    #[cfg(feature = "mpi")]
    {
        super::mpi::rank() == 0
    }
    #[cfg(not(feature = "mpi"))]
    {
        true
    }
}

/// What `render` renders a frame from: its flags and what it made of them. One process
/// needs only the scene, backend and settings; the ranks of an MPI job also compare (or
/// send) the sky and read the MPI flags.
#[derive(Clone, Copy)]
pub struct Frame<'a> {
    /// The command's flags (the MPI ones, and the scene's path for messages).
    pub args: &'a RenderArgs,
    /// The loaded scene.
    pub scene: &'a Scene,
    /// The sky the scene's was built from.
    pub sky: &'a SkySpec,
    /// The backend built over the scene.
    pub backend: &'a dyn Backend,
    /// The checked render settings.
    pub settings: &'a RenderSettings,
}

/// Renders the frame: `render` in one process; under mpirun the ranks share it and rank 0 gets
/// the film (the other ranks `None`, and nothing to write).
pub fn render_frame(
    f: Frame,
    control: &mut Control,
) -> Result<Option<(Film, RenderStats)>, CliError> {
    #[cfg(feature = "mpi")]
    if super::mpi::shared() {
        return super::mpi::render::frame(f, control);
    }
    #[cfg(not(feature = "mpi"))]
    let _ = (f.args, f.sky);
    clustray::render::render(f.scene, f.backend, f.settings, control)
        .map(Some)
        .map_err(CliError::from_lib)
}

/// The stored streams this process traces: all of them in one process, its share under mpirun.
pub fn bench_streams(w: Workload) -> Result<Workload, CliError> {
    #[cfg(feature = "mpi")]
    if super::mpi::shared() {
        return super::mpi::bench::share(w);
    }
    Ok(w)
}

/// The report to print: this process's in one process; under mpirun the aggregate on rank 0
/// (with every rank's rows) and `None` on the other ranks.
/// A rank's failure after the streams were shared is reported by rank 0.
pub fn bench_report(r: Result<BenchReport, CliError>) -> Result<Option<BenchReport>, CliError> {
    #[cfg(feature = "mpi")]
    if super::mpi::shared() {
        return super::mpi::bench::gather(r);
    }
    r.map(Some)
}
