//! Rendering and benchmarking across the ranks of an MPI job (`--features mpi`, OpenMPI through
//! the `mpi` crate): `mpirun -np N clustray render|bench ...` with the usual command line.
//!
//! MPI is started only when a launcher started the process (its environment names a rank), so
//! an MPI build run as a plain `clustray` behaves as a build without the feature. With one rank
//! nothing changes either: the render and the benchmark run as in one process.
//!
//! With several ranks:
//! - **Set-up is agreed before any shared work** ([`agree`]): every rank says whether its
//!   set-up (flags, scene, backend) succeeded; if any failed, one rank reports (rank 0 when it
//!   failed itself, so a bad flag or scene reads exactly as in one process) and every rank exits
//!   with that rank's status. Commands that never reach a shared phase agree on the way out
//!   ([`settle`]).
//! - **A failure once work is shared aborts the job** (`MPI_Abort`) after the failing rank has
//!   printed its message; only rank 0 writes files, and only after every pixel has arrived, so
//!   nothing is left behind.
//! - `render` ([`render`]): rank 0 loads the scene as in one process; the other ranks load it
//!   from the same path (checked to be the same mesh) or receive it (`--broadcast-scene`); the
//!   image is split into units of whole tiles which the ranks render with
//!   [`clustray::render::render_pixels`]; rank 0 gathers their sums in tile order, so the image
//!   is byte-identical to one process's.
//! - `bench` ([`bench`]): every rank builds the same stored streams and traces its share; rank 0
//!   reports per-rank and aggregate throughput.
//!
//! Test hook: `CLUSTRAY_MPI_FAIL_RANK=K` makes rank K fail after rendering its first work unit,
//! or once told there is no more work if it was given none (the suite checks that the job then
//! stops with K's message and leaves no output file).

pub mod bench;
mod codec;
mod plan;
pub mod render;

use super::CliError;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;
use std::time::Duration;

/// This process's place in the job: (rank, ranks); (0, 1) outside an MPI job.
static PLACE: OnceLock<(i32, i32)> = OnceLock::new();
/// The set-up agreement has been made (it is made once per command).
static AGREED: AtomicBool = AtomicBool::new(false);

/// Environment variables by which MPI launchers (OpenMPI's mpirun, PMIx and PMI launchers such
/// as Slurm's srun or MPICH's Hydra) tell a process it is one rank of a job.
const LAUNCHER_VARS: [&str; 4] = ["OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE"];

/// Keeps MPI initialised while it lives; finalises it when dropped.
pub struct Session {
    _universe: Option<mpi::environment::Universe>,
}

/// Starts MPI when a launcher started this process; returns the session to keep until the end.
pub fn start() -> Result<Session, String> {
    if !LAUNCHER_VARS.iter().any(|v| std::env::var_os(v).is_some()) {
        let _ = PLACE.set((0, 1));
        return Ok(Session { _universe: None });
    }
    // Rank 0 runs its scheduler on one thread and renders on others; only one thread at a time
    // calls MPI, which is what `Serialized` allows.
    let Some((universe, provided)) = mpi::initialize_with_threading(mpi::Threading::Serialized)
    else {
        return Err("MPI was already initialised".into());
    };
    if provided < mpi::Threading::Serialized {
        return Err(format!(
            "the MPI library provides thread level {provided:?}; clustray needs Serialized"
        ));
    }
    let world = universe.world();
    let _ = PLACE.set((world.rank(), world.size()));
    Ok(Session {
        _universe: Some(universe),
    })
}

/// This process's rank (0 outside an MPI job).
pub fn rank() -> i32 {
    PLACE.get().map_or(0, |p| p.0)
}

/// The number of ranks of the job (1 outside an MPI job).
pub fn ranks() -> i32 {
    PLACE.get().map_or(1, |p| p.1)
}

/// True when this process is one of several ranks.
pub fn shared() -> bool {
    ranks() > 1
}

/// The world communicator (valid while the [`Session`] lives).
fn world() -> SimpleCommunicator {
    SimpleCommunicator::world()
}

/// Prints `e` as this rank's error: as in one process on rank 0, prefixed with the rank
/// elsewhere.
fn print_error(e: &CliError) {
    if rank() == 0 {
        eprintln!("clustray: error: {}", e.message);
    } else {
        eprintln!("clustray: error: rank {}: {}", rank(), e.message);
    }
}

/// How long `MPI_Abort` may take to end this process before the watchdog does.
const ABORT_GRACE: Duration = Duration::from_secs(10);

/// A failure while the ranks share work: prints it and aborts the whole job with its status.
///
/// `MPI_Abort` normally ends every rank. Should it neither return nor end this process (Open
/// MPI's abort path ends in `exit`, which runs the C++ libraries' exit handlers while their
/// worker threads live, and PMIx aborts have hung in the past), a watchdog ends the process
/// after [`ABORT_GRACE`], and the launcher, seeing a rank die, stops the others: a failed job
/// never hangs.
fn abort(e: &CliError) -> ! {
    print_error(e);
    let _ = std::io::stderr().flush();
    std::thread::spawn(|| {
        std::thread::sleep(ABORT_GRACE);
        std::process::abort()
    });
    world().abort(e.status.max(1))
}

/// An error already printed by the rank that reports it (or to be kept silent on this one).
fn reported(status: i32) -> CliError {
    CliError {
        status,
        message: String::new(),
    }
}

/// Every rank says whether its part so far succeeded (collective: every rank calls it the same
/// number of times). `Ok` when all did; otherwise the reporting rank (rank 0 if it failed, else
/// the lowest failing rank) prints its error and every rank gets an already-reported error
/// with that rank's status.
pub fn agree(own: Result<(), &CliError>) -> Result<(), CliError> {
    let mine: i32 = match own {
        Ok(()) => 0,
        Err(e) => e.status.max(1),
    };
    let mut all = vec![0i32; ranks() as usize];
    world().all_gather_into(&mine, &mut all[..]);
    AGREED.store(true, Ordering::SeqCst);
    let Some(reporter) = all.iter().position(|&s| s != 0) else {
        return Ok(());
    };
    if reporter == rank() as usize {
        if let Err(e) = own {
            print_error(e);
        }
    }
    Err(reported(all[reporter]))
}

/// The exit status of a command run on several ranks: makes the set-up agreement if the
/// command did not reach it (so a failure before it is reported once), then prints this
/// rank's own later failure, if any.
pub fn settle(result: Result<(), CliError>) -> i32 {
    if !AGREED.load(Ordering::SeqCst) {
        return match agree(result.as_ref().map(|_| ())) {
            Ok(()) => 0,
            Err(e) => e.status,
        };
    }
    match result {
        Ok(()) => 0,
        Err(e) => {
            if !e.message.is_empty() {
                print_error(&e);
            }
            e.status
        }
    }
}

/// The simulated failure of the test hook, when it names this rank.
fn simulated_failure() -> Option<CliError> {
    let k: i32 = std::env::var("CLUSTRAY_MPI_FAIL_RANK")
        .ok()?
        .trim()
        .parse()
        .ok()?;
    (k == rank()).then(|| CliError::failed("simulated failure (CLUSTRAY_MPI_FAIL_RANK)"))
}

/// Broadcasts `bytes` from rank 0 (whose `bytes` are sent; the others' are replaced), in
/// pieces that fit MPI's 32-bit counts.
fn broadcast_bytes(bytes: &mut Vec<u8>) {
    const PIECE: usize = 1 << 30;
    let world = world();
    let root = world.process_at_rank(0);
    let mut len = bytes.len() as u64;
    root.broadcast_into(&mut len);
    if rank() != 0 {
        *bytes = vec![0u8; len as usize];
    }
    for piece in bytes.chunks_mut(PIECE) {
        root.broadcast_into(piece);
    }
}
