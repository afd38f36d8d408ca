//! The texture maps of a scene sent between ranks: every image once, as the bytes rank 0
//! decoded (its file's, or those embedded in a glTF; the receivers decode the same bytes, so
//! they sample the same texels), then
//! each material's map slots naming an image by its place in that list.

use super::{Reader, Writer};
use clustray::scene::texture::{Channel, ColorSpace, MapOptions, Texture, TextureMap};
use clustray::scene::{Material, MaterialTextures};
use glam::Vec2;
use std::path::Path;
use std::sync::Arc;

/// The slots of a material's maps, in the order they are sent.
fn slots(t: &MaterialTextures) -> [&Option<TextureMap>; 6] {
    let MaterialTextures {
        diffuse,
        specular,
        alpha,
        bump,
        normal,
        metallic_roughness,
    } = t;
    [diffuse, specular, alpha, bump, normal, metallic_roughness]
}

/// The distinct images the materials use, in first-use order.
fn images(materials: &[Material]) -> Vec<Arc<Texture>> {
    let mut out: Vec<Arc<Texture>> = Vec::new();
    for m in materials {
        for map in slots(&m.textures).into_iter().flatten() {
            if !out.iter().any(|t| Arc::ptr_eq(t, &map.texture)) {
                out.push(map.texture.clone());
            }
        }
    }
    out
}

fn channel_code(c: Channel) -> u8 {
    match c {
        Channel::R => 0,
        Channel::G => 1,
        Channel::B => 2,
        Channel::Alpha => 3,
        Channel::Luminance => 4,
    }
}

fn channel_of(code: u8) -> Result<Channel, String> {
    [
        Channel::R,
        Channel::G,
        Channel::B,
        Channel::Alpha,
        Channel::Luminance,
    ]
    .get(code as usize)
    .copied()
    .ok_or_else(|| "bad texture channel from rank 0".to_string())
}

/// Appends the images (their files' bytes, read again from where rank 0 loaded them) and every
/// material's map slots. Fails if an image file cannot be read any more.
pub fn put(w: &mut Writer, materials: &[Material]) -> Result<(), String> {
    let images = images(materials);
    w.u64(images.len() as u64);
    for t in &images {
        let path = t.path();
        let bytes = t.encoded().map_err(|e| {
            format!(
                "{}: cannot read the texture to send it: {e}",
                path.display()
            )
        })?;
        w.str(&path.to_string_lossy());
        w.u64(bytes.len() as u64);
        w.bytes.extend_from_slice(&bytes);
    }
    for m in materials {
        for slot in slots(&m.textures) {
            let Some(TextureMap {
                texture,
                options,
                color_space,
                channel,
            }) = slot
            else {
                w.u8(0);
                continue;
            };
            w.u8(1);
            let index = images.iter().position(|t| Arc::ptr_eq(t, texture));
            w.u64(index.unwrap_or(0) as u64);
            let MapOptions {
                scale,
                offset,
                clamp,
                bump_multiplier,
                channel: option_channel,
                factor,
            } = options;
            let f = factor.to_array();
            for x in [
                scale.x,
                scale.y,
                offset.x,
                offset.y,
                *bump_multiplier,
                f[0],
                f[1],
                f[2],
                f[3],
            ] {
                w.f32(x);
            }
            w.u8(u8::from(*clamp));
            w.u8(option_channel.map_or(255, channel_code));
            w.u8(match color_space {
                ColorSpace::Srgb => 0,
                ColorSpace::Linear => 1,
            });
            w.u8(channel_code(*channel));
        }
    }
    Ok(())
}

/// Reads what [`put`] wrote and sets the maps of `materials` (received just before, in the
/// same order).
pub fn get(r: &mut Reader, materials: &mut [Material]) -> Result<(), String> {
    let n = r.count(1)?;
    let mut images = Vec::with_capacity(n);
    for _ in 0..n {
        let name = r.str()?;
        let len = r.count(1)?;
        let bytes = r.take(len)?;
        let texture = Texture::decode(Path::new(&name), bytes)
            .map_err(|e| format!("{name}: rank 0's texture does not decode here: {e}"))?;
        images.push(Arc::new(texture));
    }
    for m in materials {
        let mut maps: [Option<TextureMap>; 6] = Default::default();
        for map in &mut maps {
            if r.u8()? == 0 {
                continue;
            }
            let index = r.u64()? as usize;
            let texture = images
                .get(index)
                .cloned()
                .ok_or("bad texture index from rank 0")?;
            let [sx, sy, ox, oy, bump_multiplier] =
                [r.f32()?, r.f32()?, r.f32()?, r.f32()?, r.f32()?];
            let factor = glam::Vec4::new(r.f32()?, r.f32()?, r.f32()?, r.f32()?);
            let clamp = r.u8()? != 0;
            let option_channel = match r.u8()? {
                255 => None,
                c => Some(channel_of(c)?),
            };
            let color_space = match r.u8()? {
                0 => ColorSpace::Srgb,
                1 => ColorSpace::Linear,
                _ => return Err("bad texture colour space from rank 0".into()),
            };
            *map = Some(TextureMap {
                texture,
                options: MapOptions {
                    scale: Vec2::new(sx, sy),
                    offset: Vec2::new(ox, oy),
                    clamp,
                    bump_multiplier,
                    channel: option_channel,
                    factor,
                },
                color_space,
                channel: channel_of(r.u8()?)?,
            });
        }
        let [diffuse, specular, alpha, bump, normal, metallic_roughness] = maps;
        m.textures = MaterialTextures {
            diffuse,
            specular,
            alpha,
            bump,
            normal,
            metallic_roughness,
        };
    }
    Ok(())
}
