//! The render settings sent between ranks: every field of [`RenderSettings`] (and of the
//! structs it holds) written and read by one [`Field`] impl, listed once for both directions.

use super::{Reader, Writer};
use clustray::cluster::{ClusterParams, Order};
use clustray::render::{Caustics, PhotonParams, RenderSettings, TextureFilter};
use clustray::scene::CameraDesc;
use clustray::sky::Sky;
use glam::Vec3;

/// The byte an order travels as.
pub(super) fn order_code(o: Order) -> u8 {
    match o {
        Order::Auto => 0,
        Order::Generation => 1,
        Order::Random => 2,
        Order::Clustered => 3,
    }
}

/// The order of a byte written by [`order_code`].
pub(super) fn order_of(code: u8) -> Option<Order> {
    [
        Order::Auto,
        Order::Generation,
        Order::Random,
        Order::Clustered,
    ]
    .get(code as usize)
    .copied()
}

/// A value of the settings message, written and read by one impl, so the two directions
/// cannot drift apart.
pub(super) trait Field: Sized {
    /// Appends the value.
    fn put(&self, w: &mut Writer);
    /// Reads a value written by [`Field::put`].
    fn get(r: &mut Reader) -> Result<Self, String>;
}

/// [`Field`] for a struct: its fields one after another, in the order listed (the order on
/// the wire), each as its own [`Field`]. The list is written once; its exhaustive pattern and
/// literal make a field added to the struct a compile error here.
macro_rules! struct_field {
    ($ty:ident { $($f:ident),* $(,)? }) => {
        impl Field for $ty {
            fn put(&self, w: &mut Writer) {
                let $ty { $($f),* } = self;
                $($f.put(w);)*
            }
            fn get(r: &mut Reader) -> Result<$ty, String> {
                // Struct literal fields are evaluated in the order written.
                Ok($ty { $($f: Field::get(r)?),* })
            }
        }
    };
}

struct_field!(RenderSettings {
    width,
    height,
    spp,
    max_depth,
    rr_depth,
    order,
    cluster,
    seed,
    max_paths,
    shadow_clusters,
    camera,
    sky,
    texture_filter,
    caustics,
});
struct_field!(ClusterParams {
    angle_deg,
    cells,
    max_cluster,
    min_cluster,
});
struct_field!(CameraDesc {
    position,
    target,
    up,
    fov_y_deg,
});

impl Field for u32 {
    fn put(&self, w: &mut Writer) {
        w.u32(*self);
    }
    fn get(r: &mut Reader) -> Result<u32, String> {
        r.u32()
    }
}

impl Field for f32 {
    fn put(&self, w: &mut Writer) {
        w.f32(*self);
    }
    fn get(r: &mut Reader) -> Result<f32, String> {
        r.f32()
    }
}

impl Field for Vec3 {
    fn put(&self, w: &mut Writer) {
        w.vec3(*self);
    }
    fn get(r: &mut Reader) -> Result<Vec3, String> {
        r.vec3()
    }
}

/// As 8 bytes, whatever the platform's `usize`.
impl Field for usize {
    fn put(&self, w: &mut Writer) {
        w.u64(*self as u64);
    }
    fn get(r: &mut Reader) -> Result<usize, String> {
        Ok(r.u64()? as usize)
    }
}

/// One byte, 0 or 1 (any other value reads as true).
impl Field for bool {
    fn put(&self, w: &mut Writer) {
        w.u8(u8::from(*self));
    }
    fn get(r: &mut Reader) -> Result<bool, String> {
        Ok(r.u8()? != 0)
    }
}

impl Field for Order {
    fn put(&self, w: &mut Writer) {
        w.u8(order_code(*self));
    }
    fn get(r: &mut Reader) -> Result<Order, String> {
        order_of(r.u8()?).ok_or_else(|| "bad order code from rank 0".into())
    }
}

/// One byte: 0 trilinear, 1 bilinear.
impl Field for TextureFilter {
    fn put(&self, w: &mut Writer) {
        w.u8(match self {
            TextureFilter::Trilinear => 0,
            TextureFilter::Bilinear => 1,
        });
    }
    fn get(r: &mut Reader) -> Result<TextureFilter, String> {
        match r.u8()? {
            0 => Ok(TextureFilter::Trilinear),
            1 => Ok(TextureFilter::Bilinear),
            c => Err(format!("bad texture filter code {c} from rank 0")),
        }
    }
}

/// One byte (0 paths, 1 photons); for photons the photon count and the radius, each a byte
/// (1: the value follows, 0: the default) and the value.
impl Field for Caustics {
    fn put(&self, w: &mut Writer) {
        match self {
            Caustics::Paths => w.u8(0),
            Caustics::Photons(p) => {
                w.u8(1);
                w.u8(u8::from(p.per_pass.is_some()));
                p.per_pass.unwrap_or(0).put(w);
                w.u8(u8::from(p.radius.is_some()));
                p.radius.unwrap_or(0.0).put(w);
            }
        }
    }
    fn get(r: &mut Reader) -> Result<Caustics, String> {
        match r.u8()? {
            0 => Ok(Caustics::Paths),
            1 => {
                let has_count = r.u8()? != 0;
                let count = u32::get(r)?;
                let has_radius = r.u8()? != 0;
                let radius = f32::get(r)?;
                Ok(Caustics::Photons(PhotonParams {
                    per_pass: has_count.then_some(count),
                    radius: has_radius.then_some(radius),
                }))
            }
            c => Err(format!("bad caustics code {c} from rank 0")),
        }
    }
}

/// A byte (1: a camera follows, 0: none), then the camera.
impl Field for Option<CameraDesc> {
    fn put(&self, w: &mut Writer) {
        match self {
            Some(c) => {
                w.u8(1);
                c.put(w);
            }
            None => w.u8(0),
        }
    }
    fn get(r: &mut Reader) -> Result<Option<CameraDesc>, String> {
        Ok(match r.u8()? {
            0 => None,
            _ => Some(CameraDesc::get(r)?),
        })
    }
}

/// The command line gives the sky through the scene (see `put_sky`), never in the settings; a
/// sky in the settings is marked (one byte, 1) so the receiver refuses it rather than
/// rendering without it.
impl Field for Option<Sky> {
    fn put(&self, w: &mut Writer) {
        w.u8(u8::from(self.is_some()));
    }
    fn get(r: &mut Reader) -> Result<Option<Sky>, String> {
        if r.u8()? != 0 {
            return Err(
                "the settings from rank 0 carry their own sky, which cannot be sent".into(),
            );
        }
        Ok(None)
    }
}

/// Appends the settings.
pub fn put_settings(w: &mut Writer, s: &RenderSettings) {
    s.put(w);
}

/// Reads settings written by [`put_settings`].
pub fn get_settings(r: &mut Reader) -> Result<RenderSettings, String> {
    RenderSettings::get(r)
}
