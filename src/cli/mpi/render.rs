//! `clustray render` on several ranks.
//!
//! Every rank runs the one-process set-up (flags, sidecar, scene, backend; the default) and
//! calls [`frame`] where one process would call `render`; with `--broadcast-scene` only rank 0
//! does, and the others run [`broadcast_worker`], which takes the scene and settings from it.
//! Then, in the same order on every rank: the set-up agreement, rank 0's job (settings,
//! schedule, unit size, the scene's digest or the scene itself) broadcast and checked, a second
//! agreement, and the shared render:
//! - the image is cut into units of whole tiles ([`Plan`]); a rank renders a unit with
//!   `render_pixels` in its own thread pool and sends its 22 floats per pixel to rank 0;
//! - rank 0 renders units too, on its pool, while a scheduler thread of its own hands units out
//!   (`dynamic`: two in hand per rank, one more per result) or only collects them (`static`:
//!   unit `u` on rank `u mod N`), and places each result at its pixels' ordinals;
//! - rank 0 builds the film from all the sums in ordinal order, as `render` does, so the image
//!   is the one-process image bit for bit, and alone writes the files.

use super::codec::{self, RankStats, Reader, Writer};
use super::plan::{Plan, Schedule};
use super::{abort, agree, broadcast_bytes, rank, ranks, simulated_failure, world};
use crate::cli::distribute::Frame;
use crate::cli::render::RenderArgs;
use crate::cli::CliError;
use clap::Args;
use clustray::backend::{Backend, BuildQuality};
use clustray::cluster::{Order, AUTO_MIN_RAYS};
use clustray::render::{
    film_from_pixel_sums, render_pixels_in, Control, Film, PixelSum, RangeState, RenderSettings,
    RenderStats,
};
use clustray::scene::Scene;
use clustray::sky::{BackgroundSpec, SkySpec};
use mpi::traits::*;
use std::collections::VecDeque;
use std::io::Write as _;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Barrier, Mutex};
use std::time::{Duration, Instant};

/// The flags `clustray render` has in an MPI build (they matter only under mpirun).
#[derive(Args, Debug, Clone)]
pub struct MpiArgs {
    /// Under mpirun: rank 0 reads the scene and broadcasts it to the other ranks (for nodes
    /// without a shared filesystem); by default every rank reads SCENE itself.
    #[arg(long)]
    pub broadcast_scene: bool,
    /// Under mpirun: how work units (runs of 16x16 tiles) go to the ranks: dynamic (rank 0
    /// hands them out as ranks finish) or static (unit u to rank u mod N).
    #[arg(long, value_enum, default_value = "dynamic")]
    pub schedule: Schedule,
    /// Under mpirun: tiles per work unit (0 = derived from the image, spp and rank count).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=16384))]
    pub unit_tiles: u32,
}

/// Message tags.
const TAG_UNIT: i32 = 1;
const TAG_RESULT: i32 = 2;
const TAG_STATS: i32 = 3;
/// The unit number that tells a rank there is no more work.
const NO_MORE: u64 = u64::MAX;
/// Units a rank holds under the dynamic schedule: the one it renders and the next, so it never
/// waits for rank 0 between units.
const IN_HAND: usize = 2;
/// How long rank 0's scheduler sleeps when no result is waiting (it shares rank 0's cores with
/// the rank's own rendering, so it must not spin).
const POLL: Duration = Duration::from_micros(500);
/// Floats per pixel in a result.
const FLOATS: usize = PixelSum::FLOATS;

/// What rank 0 tells every rank before the shared render.
struct Job {
    settings: RenderSettings,
    schedule: Schedule,
    unit_tiles: usize,
    /// Digest of rank 0's scene (0 when the scene itself is sent).
    scene_digest: u64,
}

/// Digest of the scene and its sky as this rank loaded them.
fn scene_digest(scene: &Scene, sky: &SkySpec) -> Result<u64, CliError> {
    let mut w = Writer::default();
    codec::put_scene(&mut w, scene).map_err(CliError::failed)?;
    codec::put_sky(&mut w, sky, &scene.sky, None);
    Ok(codec::digest(&w.bytes))
}

fn settings_bytes(s: &RenderSettings) -> Vec<u8> {
    let mut w = Writer::default();
    codec::put_settings(&mut w, s);
    w.bytes
}

impl Job {
    /// Rank 0's job for its loaded scene and checked settings.
    fn new(f: Frame) -> Result<Job, CliError> {
        let (a, settings) = (f.args, f.settings);
        if settings.sky.is_some() {
            return Err(CliError::failed(
                "a sky given in the render settings cannot be shared between ranks",
            ));
        }
        let unit_tiles = match a.mpi.unit_tiles {
            0 => {
                let per_pass = settings.paths_per_pass().map_err(CliError::from_lib)?;
                let tris = f.scene.mesh.triangle_count();
                let clustered = settings.order.resolve(tris, per_pass) == Order::Clustered;
                Plan::auto_unit_tiles(
                    settings.width,
                    settings.height,
                    settings.spp,
                    ranks() as usize,
                    per_pass,
                    clustered.then_some(AUTO_MIN_RAYS),
                )
            }
            t => t as usize,
        };
        Ok(Job {
            settings: settings.clone(),
            schedule: a.mpi.schedule,
            unit_tiles,
            scene_digest: if a.mpi.broadcast_scene {
                0
            } else {
                scene_digest(f.scene, f.sky)?
            },
        })
    }

    /// The job's bytes; with the scene, its sky and the environment map file's bytes
    /// (`--broadcast-scene`).
    fn encode(&self, scene: Option<(&Scene, &SkySpec)>) -> Result<Vec<u8>, CliError> {
        let mut w = Writer::default();
        w.bytes.push(match self.schedule {
            Schedule::Dynamic => 0,
            Schedule::Static => 1,
        });
        w.bytes
            .extend_from_slice(&(self.unit_tiles as u64).to_le_bytes());
        w.bytes.extend_from_slice(&self.scene_digest.to_le_bytes());
        codec::put_settings(&mut w, &self.settings);
        if let Some((scene, spec)) = scene {
            codec::put_scene(&mut w, scene).map_err(CliError::failed)?;
            let file = match &spec.background {
                BackgroundSpec::Map(m) => Some(
                    std::fs::read(&m.file)
                        .map_err(|e| CliError::failed(format!("{}: {e}", m.file.display())))?,
                ),
                BackgroundSpec::Constant(_) => None,
            };
            codec::put_sky(&mut w, spec, &scene.sky, file.as_deref());
        }
        Ok(w.bytes)
    }

    /// Decodes rank 0's job, and the scene when `with_scene`.
    fn decode(bytes: &[u8], with_scene: bool) -> Result<(Job, Option<Scene>), CliError> {
        let bad = |e: String| CliError::failed(e);
        if bytes.len() < 17 {
            return Err(bad("the job from rank 0 is truncated".into()));
        }
        let schedule = if bytes[0] == 0 {
            Schedule::Dynamic
        } else {
            Schedule::Static
        };
        let word = |i: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&bytes[i..i + 8]);
            u64::from_le_bytes(a)
        };
        let (unit_tiles, scene_digest) = (word(1) as usize, word(9));
        let mut r = Reader::new(&bytes[17..], "the job");
        let settings = codec::get_settings(&mut r).map_err(bad)?;
        let scene = if with_scene {
            let mut scene = codec::get_scene(&mut r).map_err(bad)?;
            let temp = std::env::temp_dir().join(format!(
                "clustray-envmap-rank{}-{}",
                rank(),
                std::process::id()
            ));
            scene.sky = codec::get_sky(&mut r, &temp).map_err(bad)?;
            Some(scene)
        } else {
            None
        };
        if !r.rest().is_empty() {
            return Err(bad("the job from rank 0 has trailing bytes".into()));
        }
        Ok((
            Job {
                settings,
                schedule,
                unit_tiles,
                scene_digest,
            },
            scene,
        ))
    }

    fn plan(&self) -> Plan {
        Plan::new(self.settings.width, self.settings.height, self.unit_tiles)
    }
}

/// Where one process renders: the ranks share the frame; rank 0 gets the film (and the summed
/// counters), the other ranks `None`. Collective.
pub fn frame(f: Frame, control: &mut Control) -> Result<Option<(Film, RenderStats)>, CliError> {
    let Frame {
        args: a,
        scene,
        sky,
        backend,
        ..
    } = f;
    agree(Ok(()))?;
    let mut bytes = Vec::new();
    let job = if rank() == 0 {
        let job = Job::new(f).and_then(|j| {
            bytes = j.encode(a.mpi.broadcast_scene.then_some((scene, sky)))?;
            Ok(j)
        });
        // A failure here is rank 0's own: it must still take part in the broadcast.
        broadcast_bytes(&mut bytes);
        job
    } else {
        broadcast_bytes(&mut bytes);
        check_job(f, &bytes)
    };
    agree(job.as_ref().map(|_| ()))?;
    let job = job?;
    if rank() == 0 {
        let t = Instant::now();
        let (film, stats, per_rank) = gather(&job, scene, backend, control);
        if !a.quiet {
            print_ranks(&job, &per_rank, t.elapsed().as_secs_f64());
        }
        Ok(Some((film, stats)))
    } else {
        serve(&job, scene, backend);
        Ok(None)
    }
}

/// A rank that loaded the scene itself checks rank 0's job against its own set-up.
fn check_job(f: Frame, bytes: &[u8]) -> Result<Job, CliError> {
    // An empty job: rank 0 failed to make one and reports it.
    if bytes.is_empty() {
        return Err(CliError::failed(String::new()));
    }
    let (job, _) = Job::decode(bytes, false)?;
    if settings_bytes(&job.settings) != settings_bytes(f.settings) {
        return Err(CliError::failed(format!(
            "{}: the render settings here differ from rank 0's (is the scene's sidecar the same file on every node?)",
            f.args.scene.display()
        )));
    }
    if job.scene_digest != scene_digest(f.scene, f.sky)? {
        return Err(CliError::failed(format!(
            "{}: the scene here differs from rank 0's (is it the same file on every node? --broadcast-scene sends rank 0's)",
            f.args.scene.display()
        )));
    }
    Ok(job)
}

/// A rank other than 0 under `--broadcast-scene`: takes the settings and scene from rank 0,
/// builds its backend and shares the render. Collective, like [`frame`].
pub fn broadcast_worker(a: RenderArgs) -> Result<(), CliError> {
    agree(Ok(()))?;
    let mut bytes = Vec::new();
    broadcast_bytes(&mut bytes);
    let ready = if bytes.is_empty() {
        Err(CliError::failed(String::new()))
    } else {
        prepare(&a, &bytes)
    };
    agree(ready.as_ref().map(|_| ()))?;
    let (job, scene, pool, backend) = ready?;
    pool.install(|| serve(&job, &scene, backend.as_ref()));
    Ok(())
}

type Prepared = (Job, Scene, rayon::ThreadPool, Box<dyn Backend>);

fn prepare(a: &RenderArgs, bytes: &[u8]) -> Result<Prepared, CliError> {
    let (job, scene) = Job::decode(bytes, true)?;
    let scene = scene.ok_or_else(|| CliError::failed("no scene from rank 0"))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .map_err(|e| CliError::failed(format!("cannot start worker threads: {e}")))?;
    let choice = crate::cli::render::backend_choice(a)?;
    let quality = crate::cli::render::parse_build_quality(a.build_quality.as_deref())?
        .unwrap_or(BuildQuality::for_triangles(scene.mesh.triangle_count()));
    let backend = pool
        .install(|| clustray::backend::build(&scene, choice, quality))
        .map_err(CliError::from_lib)?
        .backend;
    Ok((job, scene, pool, backend))
}

/// Renders one unit (its caller decides what a failure does: a rank other than 0 aborts the
/// job; rank 0's rendering tells its scheduler thread, which aborts).
fn render_unit(
    job: &Job,
    scene: &Scene,
    backend: &dyn Backend,
    pixels: std::ops::Range<usize>,
    control: &mut Control,
    state: &mut RangeState,
) -> Result<(Vec<PixelSum>, RenderStats), CliError> {
    render_pixels_in(scene, backend, &job.settings, pixels, control, state)
        .map_err(CliError::from_lib)
}

/// A rank other than 0: renders the units it is given (or its static share), sends each
/// result to rank 0, then its counters.
fn serve(job: &Job, scene: &Scene, backend: &dyn Backend) {
    let plan = job.plan();
    let world = world();
    let root = world.process_at_rank(0);
    let (me, n) = (rank() as usize, ranks() as usize);
    let mut mine = RankStats::default();
    let mut statics = plan.static_units(me, n);
    let mut queue: VecDeque<usize> = VecDeque::new();
    let mut no_more = false;
    let mut fail = simulated_failure();
    let mut state = RangeState::default();
    loop {
        let unit = match job.schedule {
            Schedule::Static => statics.next(),
            Schedule::Dynamic => {
                while queue.is_empty() && !no_more {
                    let (u, _) = root.receive_with_tag::<u64>(TAG_UNIT);
                    if u == NO_MORE {
                        no_more = true;
                    } else {
                        queue.push_back(u as usize);
                    }
                }
                queue.pop_front()
            }
        };
        let Some(u) = unit else { break };
        if u >= plan.len() {
            abort(&CliError::failed(format!(
                "rank 0 sent unit {u} of {}",
                plan.len()
            )));
        }
        let range = plan.range(u);
        let (sums, stats) = render_unit(
            job,
            scene,
            backend,
            range.clone(),
            &mut Control::default(),
            &mut state,
        )
        .unwrap_or_else(|e| abort(&e));
        if let Some(e) = fail.take() {
            abort(&e);
        }
        mine.add(range.len(), &stats);
        let floats: Vec<f32> = sums.iter().flat_map(|s| s.to_floats()).collect();
        root.send_with_tag(&floats[..], TAG_RESULT);
    }
    // The test hook on a rank given no unit: it fails before its counters reach rank 0.
    if let Some(e) = fail.take() {
        abort(&e);
    }
    root.send_with_tag(&mine.to_floats()[..], TAG_STATS);
}

/// What rank 0's rendering and its scheduler thread share.
struct Shared<'a> {
    job: &'a Job,
    plan: Plan,
    /// Next unit to hand out (dynamic schedule).
    next: AtomicUsize,
    /// Pixels finished on any rank (progress).
    done_px: AtomicUsize,
    /// Units rank 0 has finished itself.
    local_units: AtomicUsize,
    /// Rank 0's own rendering failed: the scheduler aborts the job with this error.
    failed: AtomicBool,
    failure: Mutex<Option<CliError>>,
    /// Passed by the scheduler thread once every other rank holds its first units.
    handed_out: Barrier,
}

impl Shared<'_> {
    fn take(&self) -> Option<usize> {
        let u = self.next.fetch_add(1, Ordering::SeqCst);
        (u < self.plan.len()).then_some(u)
    }
}

/// Rank 0: renders its units while its scheduler thread collects everyone else's; returns the
/// film, the summed counters and every rank's own.
fn gather(
    job: &Job,
    scene: &Scene,
    backend: &dyn Backend,
    control: &mut Control,
) -> (Film, RenderStats, Vec<RankStats>) {
    let t0 = Instant::now();
    let sh = Shared {
        job,
        plan: job.plan(),
        next: AtomicUsize::new(0),
        done_px: AtomicUsize::new(0),
        local_units: AtomicUsize::new(0),
        failed: AtomicBool::new(false),
        failure: Mutex::new(None),
        handed_out: Barrier::new(2),
    };
    let total = sh.plan.pixels().max(1) as f64;
    let ((local, mine), (buf, remote)) = std::thread::scope(|s| {
        let scheduler = s.spawn(|| schedule(&sh));
        // The other ranks get their first units before rank 0 takes any.
        sh.handed_out.wait();
        let local = render_local(&sh, scene, backend, control);
        let local = match local {
            Ok(l) => l,
            Err(e) => {
                if let Ok(mut f) = sh.failure.lock() {
                    *f = Some(e);
                }
                sh.failed.store(true, Ordering::SeqCst);
                Default::default()
            }
        };
        // Keep the progress moving while the other ranks finish.
        while !scheduler.is_finished() {
            if let Some(p) = control.progress.as_mut() {
                p(sh.done_px.load(Ordering::SeqCst) as f64 / total);
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let remote = match scheduler.join() {
            Ok(r) => r,
            Err(panic) => std::panic::resume_unwind(panic),
        };
        (local, remote)
    });
    let t = Instant::now();
    let mut sums: Vec<PixelSum> = buf
        .chunks_exact(FLOATS)
        .map(|c| {
            let mut f = [0f32; FLOATS];
            f.copy_from_slice(c);
            PixelSum::from_floats(&f)
        })
        .collect();
    drop(buf);
    for (u, s) in local {
        sums[sh.plan.range(u)].copy_from_slice(&s);
    }
    let film = film_from_pixel_sums(&sums, &job.settings);
    let mut per_rank = vec![mine];
    per_rank.extend(remote);
    let mut stats = RenderStats {
        order: per_rank
            .iter()
            .find(|r| r.units > 0)
            .map_or(job.settings.order, |r| r.stats.order),
        ..RenderStats::default()
    };
    let n = per_rank.len() as f64;
    for r in &per_rank {
        stats.passes += r.stats.passes;
        stats.film_s += r.stats.film_s / n;
        for (i, d) in r.stats.depths.iter().enumerate() {
            stats.add_depth(i, d);
        }
    }
    // Stage seconds as in one process: per thread, here averaged over the ranks too.
    for d in &mut stats.depths {
        d.order_s /= n;
        d.trace_s /= n;
        d.shade_s /= n;
    }
    stats.film_s += t.elapsed().as_secs_f64();
    stats.seconds = t0.elapsed().as_secs_f64();
    (film, stats, per_rank)
}

/// A unit and its pixels' sums.
type UnitSums = (usize, Vec<PixelSum>);

/// Rank 0's own rendering (on its pool, this thread).
fn render_local(
    sh: &Shared,
    scene: &Scene,
    backend: &dyn Backend,
    control: &mut Control,
) -> Result<(Vec<UnitSums>, RankStats), CliError> {
    let n = ranks() as usize;
    let total = sh.plan.pixels().max(1) as f64;
    let mut statics = sh.plan.static_units(0, n);
    let mut out = Vec::new();
    let mut mine = RankStats::default();
    let mut fail = simulated_failure();
    let mut state = RangeState::default();
    let cancel = control.cancel;
    loop {
        let unit = match sh.job.schedule {
            Schedule::Static => statics.next(),
            Schedule::Dynamic => sh.take(),
        };
        let Some(u) = unit else { break };
        let range = sh.plan.range(u);
        let len = range.len();
        let mut progress = |f: f64| {
            if let Some(p) = control.progress.as_mut() {
                p((sh.done_px.load(Ordering::SeqCst) as f64 + f * len as f64) / total);
            }
        };
        let mut unit_control = Control {
            progress: Some(&mut progress),
            cancel,
        };
        let (sums, stats) =
            render_unit(sh.job, scene, backend, range, &mut unit_control, &mut state)?;
        if let Some(e) = fail.take() {
            return Err(e);
        }
        mine.add(len, &stats);
        out.push((u, sums));
        sh.done_px.fetch_add(len, Ordering::SeqCst);
        sh.local_units.fetch_add(1, Ordering::SeqCst);
    }
    if let Some(e) = fail.take() {
        return Err(e); // the test hook, when rank 0 rendered no unit
    }
    Ok((out, mine))
}

/// Rank 0's scheduler thread: hands units out (dynamic), receives every other rank's results
/// into their pixels' places, then their counters. Aborts the job when rank 0's own rendering
/// fails or a rank sends what it was not asked for.
fn schedule(sh: &Shared) -> (Vec<f32>, Vec<RankStats>) {
    let world = world();
    let n = ranks() as usize;
    let plan = &sh.plan;
    let mut buf = vec![0f32; plan.pixels() * FLOATS];
    // The units each rank holds, in the order it returns them (MPI keeps a sender's order).
    let mut held: Vec<VecDeque<usize>> = vec![VecDeque::new(); n];
    // Ranks told there is no more work (told once: every message sent must be received).
    let mut ended = vec![false; n];
    let mut give = |r: usize, held: &mut Vec<VecDeque<usize>>| {
        let dest = world.process_at_rank(r as i32);
        match sh.take() {
            Some(u) => {
                dest.send_with_tag(&(u as u64), TAG_UNIT);
                held[r].push_back(u);
            }
            None if held[r].is_empty() && !ended[r] => {
                dest.send_with_tag(&NO_MORE, TAG_UNIT);
                ended[r] = true;
            }
            None => {}
        }
    };
    for r in 1..n {
        match sh.job.schedule {
            Schedule::Static => held[r] = plan.static_units(r, n).collect(),
            Schedule::Dynamic => {
                for _ in 0..IN_HAND {
                    give(r, &mut held);
                }
            }
        }
    }
    sh.handed_out.wait();
    let mut received = 0usize;
    while received + sh.local_units.load(Ordering::SeqCst) < plan.len() {
        if sh.failed.load(Ordering::SeqCst) {
            let e = sh
                .failure
                .lock()
                .ok()
                .and_then(|mut f| f.take())
                .unwrap_or_else(|| CliError::failed("rank 0 failed"));
            abort(&e);
        }
        let Some(status) = world.any_process().immediate_probe_with_tag(TAG_RESULT) else {
            std::thread::sleep(POLL);
            continue;
        };
        let r = status.source_rank() as usize;
        let Some(u) = held.get_mut(r).and_then(|h| h.pop_front()) else {
            abort(&CliError::failed(format!(
                "rank {r} sent a result it was not asked for"
            )));
        };
        let range = plan.range(u);
        let count = status.count(f32::equivalent_datatype()) as usize;
        if count != range.len() * FLOATS {
            abort(&CliError::failed(format!(
                "rank {r} sent {count} floats for unit {u}, expected {}",
                range.len() * FLOATS
            )));
        }
        world.process_at_rank(r as i32).receive_into_with_tag(
            &mut buf[range.start * FLOATS..range.end * FLOATS],
            TAG_RESULT,
        );
        received += 1;
        sh.done_px.fetch_add(range.len(), Ordering::SeqCst);
        if sh.job.schedule == Schedule::Dynamic {
            give(r, &mut held);
        }
    }
    let stats = (1..n)
        .map(|r| {
            let (v, _) = world
                .process_at_rank(r as i32)
                .receive_vec_with_tag::<f64>(TAG_STATS);
            RankStats::from_floats(&v).unwrap_or_else(|e| abort(&CliError::failed(e)))
        })
        .collect();
    (buf, stats)
}

/// The per-rank lines of the summary.
fn print_ranks(job: &Job, per_rank: &[RankStats], wall_s: f64) {
    let plan = job.plan();
    let sent: usize = per_rank.iter().skip(1).map(|r| r.pixels).sum();
    let mut out = std::io::stdout().lock();
    let _ = writeln!(
        out,
        "{} ranks, {} schedule, {} units of {} tile(s); {:.1} MB of pixel sums gathered; shared render {:.2} s",
        per_rank.len(),
        job.schedule.as_str(),
        plan.len(),
        plan.unit_tiles,
        (sent * FLOATS * 4) as f64 / 1e6,
        wall_s
    );
    let _ = writeln!(out, "rank  units     pixels        rays   busy s  Mrays/s");
    for (r, s) in per_rank.iter().enumerate() {
        let rays = s.stats.total_rays();
        let _ = writeln!(
            out,
            "{r:4} {:6} {:10} {:11} {:8.2} {:8.2}",
            s.units,
            s.pixels,
            rays,
            s.busy_s,
            if s.busy_s > 0.0 {
                rays as f64 / s.busy_s / 1e6
            } else {
                0.0
            }
        );
    }
}
