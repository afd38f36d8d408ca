//! `clustray gen-scene`: write a deterministic benchmark scene of exactly N triangles.

use super::CliError;
use clap::Args;
use clustray::scene::generate::{generate, generate_instanced, write_gltf, write_scene, GenParams};
use clustray::scene::{load_obj, LoadOptions};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `clustray gen-scene`.
#[derive(Args, Debug)]
pub struct GenSceneArgs {
    /// Exact number of triangles (room and light included), more than 14; with
    /// `--instances`, the instanced object's.
    #[arg(long)]
    pub triangles: usize,
    /// Place one object of `--triangles` triangles this many times as instances (written as
    /// glTF: one mesh, a node per placement) instead of filling the room with copies.
    #[arg(long, default_value_t = 0)]
    pub instances: usize,
    /// Seed of placement and displacement.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Base mesh to copy (OBJ; e.g. the Stanford bunny); default: a displaced icosphere.
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Output OBJ (with `--instances`: `.gltf`); the MTL (`.bin`) and the `.toml` camera
    /// sidecar are written beside it.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `clustray gen-scene`.
pub fn run(a: GenSceneArgs) -> Result<(), CliError> {
    if a.instances > 0 {
        return run_instanced(a);
    }
    if a.triangles <= 14 {
        return Err(CliError::usage(format!(
            "--triangles {} must be more than 14 (the room and its light)",
            a.triangles
        )));
    }
    if a.out.extension().is_none_or(|e| e != "obj") {
        return Err(CliError::usage(format!(
            "--out {}: expected a .obj path",
            a.out.display()
        )));
    }
    check_dir(&a.out)?;
    let t = Instant::now();
    let base = base_mesh(&a)?;
    let g = generate(&GenParams {
        triangles: a.triangles,
        seed: a.seed,
        base,
    })
    .map_err(|e| match e {
        clustray::Error::Setting(s) if s.setting == "triangles" => {
            CliError::usage(s.message_with("--triangles"))
        }
        clustray::Error::Setting(s) => CliError::usage(s.message_with("--mesh: the base mesh")),
        other => CliError::from_lib(other),
    })?;
    write_scene(&g, &a.out).map_err(|e| CliError::failed(e.to_string()))?;
    println!(
        "wrote {} ({} triangles, {} objects) in {:.2} s",
        a.out.display(),
        g.indices.len(),
        g.copies,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The directory `out` is to be written in exists.
fn check_dir(out: &std::path::Path) -> Result<(), CliError> {
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(CliError::usage(format!(
            "--out {}: directory {} does not exist",
            out.display(),
            dir.display()
        )));
    }
    Ok(())
}

/// The `--mesh` to copy or instance, if given.
// `..LoadOptions::default()` keeps this building while the loader gains options.
#[allow(clippy::needless_update)]
fn base_mesh(a: &GenSceneArgs) -> Result<Option<clustray::scene::Mesh>, CliError> {
    Ok(match &a.mesh {
        Some(p) => Some(
            load_obj(
                p,
                &LoadOptions {
                    ignore_sidecar: true,
                    ..LoadOptions::default()
                },
            )
            .map_err(|e| CliError::failed(e.to_string()))?
            .mesh,
        ),
        None => None,
    })
}

/// `gen-scene --instances`: one object placed as instances, written as glTF.
fn run_instanced(a: GenSceneArgs) -> Result<(), CliError> {
    if a.out.extension().is_none_or(|e| e != "gltf") {
        return Err(CliError::usage(format!(
            "--out {}: expected a .gltf path with --instances",
            a.out.display()
        )));
    }
    check_dir(&a.out)?;
    let t = Instant::now();
    let base = base_mesh(&a)?;
    let (g, to_world) = generate_instanced(
        &GenParams {
            triangles: a.triangles,
            seed: a.seed,
            base,
        },
        a.instances,
    )
    .map_err(|e| match e {
        clustray::Error::Setting(s) if s.setting == "base" => {
            CliError::usage(s.message_with("--mesh: the base mesh"))
        }
        clustray::Error::Setting(s) => {
            let flag = format!("--{}", s.setting);
            CliError::usage(s.message_with(&flag))
        }
        other => CliError::from_lib(other),
    })?;
    write_gltf(&g, &to_world, &a.out).map_err(|e| CliError::failed(e.to_string()))?;
    println!(
        "wrote {} ({} unique triangles: the room's {} and one object of {}, placed {} times: {} placed triangles) in {:.2} s",
        a.out.display(),
        g.indices.len(),
        clustray::scene::generate::ROOM_TRIANGLES,
        a.triangles,
        a.instances,
        clustray::scene::generate::ROOM_TRIANGLES as u64 + a.triangles as u64 * a.instances as u64,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
