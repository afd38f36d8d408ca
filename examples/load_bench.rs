//! Scene-loading speed and a fingerprint of what was loaded.
//!
//! ```text
//! cargo run --release --example load_bench -- SCENE.obj [--reps N] [--threads T] [--lenient]
//! ```
//! Loads the scene `N` times (default 5) on a pool of `T` threads (default: all cores) and
//! prints each time, the median and the median's MB/s (file bytes / seconds). The fingerprint
//! hashes every triangle's corner positions and normals and its material's name, in triangle
//! order, so two loaders that number vertices differently but make the same triangles print
//! the same fingerprint.

use clustray::scene::{load_obj, LoadOptions, Scene};
use std::hash::{Hash, Hasher};
use std::path::PathBuf;
use std::time::Instant;

fn fingerprint(s: &Scene) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    let m = &s.mesh;
    for (t, tri) in m.indices.iter().enumerate() {
        for &i in tri {
            m.positions[i as usize].map(f32::to_bits).hash(&mut h);
            if let Some(n) = &m.normals {
                n[i as usize].map(f32::to_bits).hash(&mut h);
            }
        }
        s.materials[m.material_ids[t] as usize].name.hash(&mut h);
    }
    h.finish()
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mut path = None;
    let mut reps = 5usize;
    let mut threads = 0usize;
    let mut lenient = false;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--reps" => reps = args.next().and_then(|v| v.parse().ok()).expect("--reps N"),
            "--threads" => {
                threads = args
                    .next()
                    .and_then(|v| v.parse().ok())
                    .expect("--threads T")
            }
            "--lenient" => lenient = true,
            _ => path = Some(PathBuf::from(a)),
        }
    }
    let path = path.expect("usage: load_bench SCENE.obj [--reps N] [--threads T] [--lenient]");
    let bytes = std::fs::metadata(&path).expect("scene file").len();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    let opts = LoadOptions {
        lenient,
        ..LoadOptions::default()
    };
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        let s = pool.install(|| load_obj(&path, &opts));
        times.push(t.elapsed().as_secs_f64());
        match s {
            Ok(s) => last = Some(s),
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(1);
            }
        }
    }
    let s = last.expect("one load");
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    let med = sorted[sorted.len() / 2];
    let fp = fingerprint(&s);
    println!(
        "{}: {} MB, {} threads: times {:?} s; median {:.3} s = {:.1} MB/s",
        path.display(),
        bytes as f64 / 1e6,
        pool.current_num_threads(),
        times
            .iter()
            .map(|t| (t * 1000.0).round() / 1000.0)
            .collect::<Vec<_>>(),
        med,
        bytes as f64 / 1e6 / med
    );
    println!(
        "{} triangles, {} vertices, normals {}, {} materials, {} warnings; fingerprint {fp:016x}",
        s.mesh.triangle_count(),
        s.mesh.positions.len(),
        s.mesh.normals.is_some(),
        s.materials.len(),
        s.warnings.len()
    );
}
