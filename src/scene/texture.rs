//! Image textures of materials (MTL `map_Kd`, `map_Ks`, `map_d`, `bump`, `norm`).
//!
//! PNG, JPEG, TGA and Radiance HDR files are decoded with the `image` crate, once per file:
//! every material using a file shares one [`Texture`] (an `Arc`). Texels keep the file's
//! precision (8-bit, 16-bit or float) and are turned into linear values when sampled:
//!
//! - colour maps (`map_Kd`, `map_Ks`) of 8- and 16-bit files are sRGB-decoded
//!   ([`ColorSpace::Srgb`]); float (HDR) files are linear already;
//! - alpha, bump and normal maps are data and read linearly; alpha channels always are;
//! - `map_d` takes the image's alpha channel when it has one (as Blender's OBJ importer does,
//!   which links the image's Alpha output), else its luminance (the MTL spec's scalar
//!   texture: a greyscale mask, which Blender would read as opaque); `-imfchan` picks a
//!   channel explicitly;
//! - bump maps (`bump`, `map_bump`) are height fields: [`TextureMap::bump`] gives the height
//!   and its gradient in (u, v) by central differences one texel apart, scaled by `-bm`;
//! - tangent-space normal maps (`norm`) decode `2 c - 1` per channel ([`TextureMap::normal`]).
//!
//! Lookups are bilinear between texel centres and repeat outside [0, 1] (`-clamp on`: the edge
//! texels extend). OBJ texture coordinates have v = 0 at the *bottom* of the image, image rows
//! start at the top: row `(1 - v) * height`. `-s` and `-o` transform coordinates as Blender's
//! importer does: `uv * scale + offset`.
//!
//! OpenEXR textures are read through the crate's OpenEXR bindings (the default layer's RGBA, as
//! linear floats), every other format through the `image` crate.

use glam::{Vec2, Vec3, Vec4};
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

mod mip;

/// Why an image file cannot be used as a texture. The message does not name the file (the
/// loader's warning does).
#[derive(Debug, thiserror::Error)]
pub enum TextureError {
    /// The OpenEXR library cannot read the file (its reason, without the file name).
    #[error("{0}")]
    Exr(String),
    /// The file cannot be read.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The bytes are not an image the `image` crate can read (PNG, JPEG, TGA, HDR).
    #[error(transparent)]
    Decode(#[from] image::ImageError),
    /// The image has no texels (width or height 0).
    #[error("the image is empty")]
    Empty,
}

/// How colour values of a texture are encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColorSpace {
    /// sRGB transfer curve (8- and 16-bit colour images); decoded to linear when sampled.
    Srgb,
    /// Linear values (data maps, float images).
    Linear,
}

/// Which channel a scalar map (`map_d`, `bump`) reads (MTL `-imfchan`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// Red.
    R,
    /// Green.
    G,
    /// Blue.
    B,
    /// Alpha (`-imfchan m`, "matte").
    Alpha,
    /// Rec. 709 luminance of the linear RGB values (`-imfchan l`).
    Luminance,
}

/// Options of a texture statement (`map_Kd -s 2 2 -clamp on file.png`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapOptions {
    /// `-s u v`: texture coordinates are multiplied by this.
    pub scale: Vec2,
    /// `-o u v`: and this is added.
    pub offset: Vec2,
    /// `-clamp on`: no repetition; lookups outside [0, 1] take the edge texels.
    pub clamp: bool,
    /// `-bm`: bump height multiplier.
    pub bump_multiplier: f32,
    /// `-imfchan`: the channel of a scalar map (`None`: the map's default).
    pub channel: Option<Channel>,
    /// Multiplies the linear RGBA looked up (glTF's `baseColorFactor` beside its texture; MTL
    /// has no such option: one).
    pub factor: Vec4,
}

impl Default for MapOptions {
    fn default() -> Self {
        MapOptions {
            scale: Vec2::ONE,
            offset: Vec2::ZERO,
            clamp: false,
            bump_multiplier: 1.0,
            channel: None,
            factor: Vec4::ONE,
        }
    }
}

/// Texel storage at the file's precision, rows from the top of the image: RGBA, or one byte
/// per texel for 8-bit grey images without alpha (bump maps, masks: a quarter of the memory
/// and of the cache lines a lookup touches).
#[derive(Debug)]
enum Texels {
    L8(Vec<u8>),
    U8(Vec<[u8; 4]>),
    U16(Vec<[u16; 4]>),
    F32(Vec<[f32; 4]>),
}

impl Texels {
    /// Bytes the texels take.
    fn bytes(&self) -> usize {
        match self {
            Texels::L8(t) => t.len(),
            Texels::U8(t) => std::mem::size_of_val(t.as_slice()),
            Texels::U16(t) => std::mem::size_of_val(t.as_slice()),
            Texels::F32(t) => std::mem::size_of_val(t.as_slice()),
        }
    }
}

/// A decoded image, shared by the materials that use it.
#[derive(Debug)]
pub struct Texture {
    path: PathBuf,
    width: u32,
    height: u32,
    has_alpha: bool,
    texels: Texels,
    /// The encoded bytes of an image that has no file of its own (glTF buffers, data URIs).
    embedded: Option<Arc<[u8]>>,
    /// Its MIP pyramids, built on first use.
    mips: mip::Pyramids,
}

/// The sRGB transfer curve's inverse: encoded value in [0, 1] to linear.
#[inline]
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// [`srgb_to_linear`] of every 8-bit value.
fn srgb_table() -> &'static [f32; 256] {
    static TABLE: OnceLock<[f32; 256]> = OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(|i| srgb_to_linear(i as f32 / 255.0)))
}

/// True if `path` looks like an OpenEXR file (by name or magic number).
fn is_exr(path: &Path) -> bool {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"))
    {
        return true;
    }
    use std::io::Read;
    let mut magic = [0u8; 4];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut magic))
        .is_ok_and(|_| magic == EXR_MAGIC)
}

/// The first four bytes of every OpenEXR file.
const EXR_MAGIC: [u8; 4] = [0x76, 0x2F, 0x31, 0x01];

/// Numbers the temporary files of [`Texture::decode`]'s OpenEXR images.
static TEMP_COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

impl Texture {
    /// Decodes an image file (PNG, JPEG, TGA, HDR, OpenEXR). The error says why it cannot be
    /// used.
    pub fn open(path: &Path) -> Result<Texture, TextureError> {
        if is_exr(path) {
            return Texture::open_exr(path);
        }
        let bytes = std::fs::read(path)?;
        Texture::decode(path, &bytes)
    }

    /// Decodes an image file's bytes as [`Texture::open`] decodes the file at `path` (which
    /// names the texture and gives the format where the bytes do not: images sent from
    /// another process decode exactly as they did there).
    pub fn decode(path: &Path, bytes: &[u8]) -> Result<Texture, TextureError> {
        if bytes.starts_with(&EXR_MAGIC) {
            // The OpenEXR library reads files: through a temporary copy.
            let temp = std::env::temp_dir().join(format!(
                "clustray-texture-{}-{}.exr",
                std::process::id(),
                TEMP_COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
            ));
            std::fs::write(&temp, bytes)?;
            let t = Texture::open_exr(&temp);
            let _ = std::fs::remove_file(&temp);
            return t.map(|t| Texture {
                path: path.to_path_buf(),
                ..t
            });
        }
        let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes));
        if let Ok(format) = image::ImageFormat::from_path(path) {
            reader.set_format(format);
        }
        let img = reader.with_guessed_format()?.decode()?;
        let (width, height) = (img.width(), img.height());
        if width == 0 || height == 0 {
            return Err(TextureError::Empty);
        }
        let has_alpha = img.color().has_alpha();
        use image::DynamicImage as D;
        let texels = match &img {
            D::ImageRgb32F(_) | D::ImageRgba32F(_) => {
                Texels::F32(img.to_rgba32f().pixels().map(|p| p.0).collect())
            }
            D::ImageLuma16(_) | D::ImageLumaA16(_) | D::ImageRgb16(_) | D::ImageRgba16(_) => {
                Texels::U16(img.to_rgba16().pixels().map(|p| p.0).collect())
            }
            D::ImageLuma8(g) => Texels::L8(g.as_raw().clone()),
            _ => Texels::U8(img.to_rgba8().pixels().map(|p| p.0).collect()),
        };
        Ok(Texture {
            path: path.to_path_buf(),
            width,
            height,
            has_alpha,
            texels,
            embedded: None,
            mips: mip::Pyramids::default(),
        })
    }

    /// Reads the default layer of an OpenEXR file (linear RGBA floats; alpha 1 where the file
    /// has no `A` channel).
    fn open_exr(path: &Path) -> Result<Texture, TextureError> {
        // The error without its leading file name (the caller's message names the file).
        let message = |e: crate::image_io::ImageError| {
            let m = e.to_string();
            let prefix = format!("{}: ", path.display());
            TextureError::Exr(m.strip_prefix(&prefix).map(str::to_string).unwrap_or(m))
        };
        let img = crate::image_io::read_exr_rgba(path).map_err(message)?;
        if img.width == 0 || img.height == 0 {
            return Err(TextureError::Empty);
        }
        Ok(Texture {
            path: path.to_path_buf(),
            width: img.width,
            height: img.height,
            has_alpha: crate::openexr::exr_has_channel(path, "A").map_err(message)?,
            texels: Texels::F32(img.data),
            embedded: None,
            mips: mip::Pyramids::default(),
        })
    }

    /// A texture from 8-bit RGBA texels, rows from the top (generated textures, tests).
    /// `None` if the sizes do not match.
    pub fn from_rgba8(width: u32, height: u32, texels: Vec<[u8; 4]>) -> Option<Texture> {
        (width > 0 && height > 0 && texels.len() as u64 == u64::from(width) * u64::from(height))
            .then(|| Texture {
                path: PathBuf::new(),
                width,
                height,
                has_alpha: true,
                texels: Texels::U8(texels),
                embedded: None,
                mips: mip::Pyramids::default(),
            })
    }

    /// The file it was read from (empty for generated textures; for an image embedded in a
    /// glTF file, that file with `#imageN`).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// [`Texture::decode`] of bytes that are not in a file of their own (an image in a
    /// `.glb` buffer or a data URI): the bytes are kept, so [`Texture::encoded`] can give
    /// them again.
    pub fn decode_embedded(name: &Path, bytes: &[u8]) -> Result<Texture, TextureError> {
        let mut t = Texture::decode(name, bytes)?;
        t.embedded = Some(Arc::from(bytes));
        Ok(t)
    }

    /// The encoded image [`Texture::decode`] turns into these texels: the embedded bytes,
    /// else the file's, else (generated 8-bit textures) a PNG of the texels. What another
    /// process decodes to get the same texture.
    pub fn encoded(&self) -> Result<Vec<u8>, TextureError> {
        if let Some(b) = &self.embedded {
            return Ok(b.to_vec());
        }
        if !self.path.as_os_str().is_empty() {
            return Ok(std::fs::read(&self.path)?);
        }
        let Texels::U8(t) = &self.texels else {
            return Err(TextureError::Empty);
        };
        let img = image::RgbaImage::from_raw(
            self.width,
            self.height,
            t.iter().flatten().copied().collect(),
        )
        .ok_or(TextureError::Empty)?;
        let mut out = std::io::Cursor::new(Vec::new());
        img.write_to(&mut out, image::ImageFormat::Png)?;
        Ok(out.into_inner())
    }

    /// Width in texels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in texels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// True if the file has an alpha channel.
    pub fn has_alpha(&self) -> bool {
        self.has_alpha
    }

    /// True for float (HDR) images, whose values are linear and may exceed 1.
    pub fn is_float(&self) -> bool {
        matches!(self.texels, Texels::F32(_))
    }

    /// Linear RGBA of texel `(x, y)`, row 0 at the top of the image; RGB sRGB-decoded when
    /// `space` is [`ColorSpace::Srgb`] and the image is not float.
    #[inline]
    pub fn texel(&self, x: u32, y: u32, space: ColorSpace) -> Vec4 {
        self.base().texel(x, y, space)
    }

    /// The texture's own texels as a level.
    #[inline]
    fn base(&self) -> mip::LevelRef<'_> {
        mip::LevelRef {
            width: self.width,
            height: self.height,
            texels: &self.texels,
        }
    }

    /// Bilinear lookup at texture coordinates `uv` (v = 0 at the bottom of the image), between
    /// texel centres, repeating outside [0, 1] or, with `clamp`, extending the edge texels.
    /// Texels are decoded to linear before they are interpolated.
    pub fn sample(&self, uv: Vec2, space: ColorSpace, clamp: bool) -> Vec4 {
        self.base().bilinear(lookup_uv(uv, clamp), space, clamp)
    }

    /// Trilinear lookup at MIP level `lod` (0: the texture's own texels, each level up half
    /// the size; fractional levels blend the two around them): bilinear in both levels
    /// ([`Texture::sample`] at level 0 and below, so `lod <= 0` gives exactly its value),
    /// the top 1x1 level for every `lod` above it. The pyramid for `space` is built on first
    /// use ([`Texture::prepare_mips`]).
    pub fn sample_lod(&self, uv: Vec2, space: ColorSpace, clamp: bool, lod: f32) -> Vec4 {
        if !(lod > 0.0) {
            return self.sample(uv, space, clamp);
        }
        let levels = self.mips.levels(self.base(), space);
        if levels.is_empty() {
            return self.sample(uv, space, clamp);
        }
        let uv = lookup_uv(uv, clamp);
        let lod = lod.min(levels.len() as f32);
        let i = lod as usize; // floor: lod > 0
                              // The levels above the texture's own texels hold linear values.
        let at = |l: usize| match l {
            0 => self.base().bilinear(uv, space, clamp),
            l => levels[l - 1].view().bilinear(uv, ColorSpace::Linear, clamp),
        };
        let a = at(i);
        let f = lod - i as f32;
        if i == levels.len() || f == 0.0 {
            return a;
        }
        a.lerp(at(i + 1), f)
    }

    /// Builds the MIP pyramid [`Texture::sample_lod`] reads in `space` now, if it is not
    /// built yet (scene loading does it for every map, in parallel, so renders do not wait).
    pub fn prepare_mips(&self, space: ColorSpace) {
        self.mips.levels(self.base(), space);
    }

    /// MIP levels above the texture's own texels (0 for a 1x1 texture).
    pub fn mip_levels(&self) -> u32 {
        32 - self.width.max(self.height).leading_zeros() - 1
    }

    /// Bytes its texels take, and its MIP pyramids built so far.
    pub fn bytes(&self) -> usize {
        self.texels.bytes() + self.mips.bytes()
    }
}

/// Texture coordinates as the lookups take them: finite (else (0, 0)), and in [0, 1] where
/// `clamp`.
#[inline]
fn lookup_uv(uv: Vec2, clamp: bool) -> Vec2 {
    let uv = if uv.is_finite() { uv } else { Vec2::ZERO };
    if clamp {
        uv.clamp(Vec2::ZERO, Vec2::ONE)
    } else {
        uv
    }
}

/// Rec. 709 luminance of linear RGB.
#[inline]
fn luminance(c: Vec4) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// One texture statement of a material: the shared image and how this material reads it.
#[derive(Clone, Debug)]
pub struct TextureMap {
    /// The image.
    pub texture: Arc<Texture>,
    /// The statement's options.
    pub options: MapOptions,
    /// How its RGB is encoded (sRGB for colour maps of 8- and 16-bit images).
    pub color_space: ColorSpace,
    /// The channel [`TextureMap::scalar`] reads.
    pub channel: Channel,
}

impl PartialEq for TextureMap {
    fn eq(&self, o: &TextureMap) -> bool {
        Arc::ptr_eq(&self.texture, &o.texture)
            && self.options == o.options
            && self.color_space == o.color_space
            && self.channel == o.channel
    }
}

/// A bump map lookup: height and its gradient, both times the bump multiplier.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BumpSample {
    /// Height.
    pub height: f32,
    /// (dh/du, dh/dv), per unit of texture coordinate.
    pub gradient: Vec2,
}

impl TextureMap {
    /// A colour map (`map_Kd`, `map_Ks`): sRGB unless the image is float.
    pub fn color_map(texture: Arc<Texture>, options: MapOptions) -> TextureMap {
        let color_space = if texture.is_float() {
            ColorSpace::Linear
        } else {
            ColorSpace::Srgb
        };
        TextureMap {
            texture,
            options,
            color_space,
            channel: Channel::Luminance,
        }
    }

    /// An alpha map (`map_d`): the alpha channel if the image has one, else luminance, unless
    /// `-imfchan` says otherwise.
    pub fn alpha_map(texture: Arc<Texture>, options: MapOptions) -> TextureMap {
        let default = if texture.has_alpha() {
            Channel::Alpha
        } else {
            Channel::Luminance
        };
        TextureMap {
            channel: options.channel.unwrap_or(default),
            texture,
            options,
            color_space: ColorSpace::Linear,
        }
    }

    /// A bump (height) map: luminance unless `-imfchan` says otherwise.
    pub fn bump_map(texture: Arc<Texture>, options: MapOptions) -> TextureMap {
        TextureMap {
            channel: options.channel.unwrap_or(Channel::Luminance),
            texture,
            options,
            color_space: ColorSpace::Linear,
        }
    }

    /// A tangent-space normal map (`norm`).
    pub fn normal_map(texture: Arc<Texture>, options: MapOptions) -> TextureMap {
        TextureMap {
            texture,
            options,
            color_space: ColorSpace::Linear,
            channel: Channel::Luminance,
        }
    }

    /// The texture coordinates after `-s` and `-o`.
    #[inline]
    pub fn transform(&self, uv: Vec2) -> Vec2 {
        uv * self.options.scale + self.options.offset
    }

    /// Linear RGBA at `uv` (a mesh's texture coordinates), from the full-resolution texels.
    pub fn sample(&self, uv: Vec2) -> Vec4 {
        self.sample_at(uv, 0.0)
    }

    /// The MIP level whose texels are `uv_width` wide, `uv_width` in the mesh's texture
    /// coordinates (the lookup's footprint, [`crate::render::Footprint`]): log2 of the
    /// texels of the largest axis it covers, after `-s`. 0 or below: the texture's own
    /// texels.
    #[inline]
    pub fn lod(&self, uv_width: f32) -> f32 {
        if !(uv_width > 0.0) {
            return 0.0;
        }
        let scale = self.options.scale.abs().max_element();
        let texels = self.texture.width.max(self.texture.height) as f32;
        (uv_width * scale * texels).log2()
    }

    /// Linear RGBA at `uv` filtered over a footprint `uv_width` wide: trilinear between the
    /// MIP levels around [`TextureMap::lod`] (`uv_width` 0: [`TextureMap::sample`]).
    #[inline]
    pub fn sample_at(&self, uv: Vec2, uv_width: f32) -> Vec4 {
        self.texture.sample_lod(
            self.transform(uv),
            self.color_space,
            self.options.clamp,
            self.lod(uv_width),
        ) * self.options.factor
    }

    /// The scalar channel at `uv` (alpha and bump maps).
    pub fn scalar(&self, uv: Vec2) -> f32 {
        let c = self.sample(uv);
        match self.channel {
            Channel::R => c.x,
            Channel::G => c.y,
            Channel::B => c.z,
            Channel::Alpha => c.w,
            Channel::Luminance => luminance(c),
        }
    }

    /// Height (times `-bm`) and its gradient in (u, v) at `uv`, by central differences one
    /// texel apart.
    pub fn bump(&self, uv: Vec2) -> BumpSample {
        BumpSample {
            height: self.options.bump_multiplier * self.scalar(uv),
            gradient: self.bump_gradient(uv),
        }
    }

    /// The gradient of [`TextureMap::bump`] alone (four lookups, not five): all the shading
    /// normal needs.
    #[inline]
    pub fn bump_gradient(&self, uv: Vec2) -> Vec2 {
        let bm = self.options.bump_multiplier;
        let s = self.options.scale;
        // One texel in the mesh's coordinates (the texture's are scaled by `-s`).
        let du = 1.0 / (self.texture.width as f32 * s.x.abs().max(1e-6));
        let dv = 1.0 / (self.texture.height as f32 * s.y.abs().max(1e-6));
        let h = |d: Vec2| self.scalar(uv + d);
        let gu = (h(Vec2::new(du, 0.0)) - h(Vec2::new(-du, 0.0))) / (2.0 * du);
        let gv = (h(Vec2::new(0.0, dv)) - h(Vec2::new(0.0, -dv))) / (2.0 * dv);
        bm * Vec2::new(gu, gv)
    }

    /// The tangent-space normal at `uv`: `2 c - 1` per channel, x and y times the map's
    /// multiplier (glTF's normal `scale`, MTL's `-bm`; 1 by default), normalised (+z if it is
    /// zero).
    pub fn normal(&self, uv: Vec2) -> Vec3 {
        let c = self.sample(uv);
        let s = self.options.bump_multiplier;
        ((2.0 * c.truncate() - Vec3::ONE) * Vec3::new(s, s, 1.0))
            .try_normalize()
            .unwrap_or(Vec3::Z)
    }

    /// Builds the MIP pyramid its lookups read ([`Texture::prepare_mips`]).
    pub fn prepare_mips(&self) {
        self.texture.prepare_mips(self.color_space);
    }
}

/// The textures a material uses (all optional; a missing file leaves its slot empty and the
/// material's constant in use).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MaterialTextures {
    /// `map_Kd`: replaces `Kd` (see the README, "Scene files").
    pub diffuse: Option<TextureMap>,
    /// `map_Ks`: replaces `Ks`.
    pub specular: Option<TextureMap>,
    /// `map_d`: replaces `d` (alpha, 1 = opaque).
    pub alpha: Option<TextureMap>,
    /// `bump` / `map_bump`: height field, with its `-bm` multiplier in the options.
    pub bump: Option<TextureMap>,
    /// `norm`: tangent-space normal map.
    pub normal: Option<TextureMap>,
    /// glTF's metallic-roughness texture (linear; roughness in green, metalness in blue, each
    /// times its factor through the map's `factor`): replaces `roughness` and `metallic`.
    pub metallic_roughness: Option<TextureMap>,
}

impl MaterialTextures {
    /// The maps shading reads with a footprint, MIP-mapped: the colour, specular and
    /// metallic-roughness maps. Alpha cut-outs are read at full resolution by the traversal
    /// (it has no footprint, and every ray and backend must see the same holes), bump and
    /// normal maps by [`crate::render::bump::perturb`] (filtering them flattens the surface:
    /// its documentation says why not).
    pub fn filtered(&self) -> impl Iterator<Item = &TextureMap> {
        [&self.diffuse, &self.specular, &self.metallic_roughness]
            .into_iter()
            .flatten()
    }

    /// True if no slot is used.
    pub fn is_empty(&self) -> bool {
        self.diffuse.is_none()
            && self.specular.is_none()
            && self.alpha.is_none()
            && self.bump.is_none()
            && self.normal.is_none()
            && self.metallic_roughness.is_none()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_textures_encode_to_a_png_that_decodes_to_their_texels() {
        let texels = vec![[1, 2, 3, 4], [250, 128, 0, 255]];
        let t = Texture::from_rgba8(2, 1, texels.clone()).expect("texture");
        let back = Texture::decode(Path::new("x.png"), &t.encoded().expect("png")).expect("decode");
        assert_eq!((back.width, back.height), (2, 1));
        for (x, want) in texels.iter().enumerate() {
            let got = back.texel(x as u32, 0, ColorSpace::Linear);
            let want = Vec4::from_array(want.map(|c| c as f32 / 255.0));
            assert!((got - want).abs().max_element() < 1e-6, "{got} {want}");
        }
    }

    /// 2x2 texture: top row red, green; bottom row blue, white (alpha 0 on white).
    fn quad() -> Arc<Texture> {
        Arc::new(
            Texture::from_rgba8(
                2,
                2,
                vec![
                    [255, 0, 0, 255],
                    [0, 255, 0, 255],
                    [0, 0, 255, 255],
                    [255, 255, 255, 0],
                ],
            )
            .unwrap(),
        )
    }

    /// A grey image without alpha is kept at one byte per texel and reads exactly as the
    /// same texels as RGBA do, in both colour spaces.
    #[test]
    fn grey_images_keep_one_byte_per_texel_and_read_as_rgba() {
        let grey = image::GrayImage::from_raw(3, 1, vec![10, 128, 250]).expect("image");
        let mut png = std::io::Cursor::new(Vec::new());
        grey.write_to(&mut png, image::ImageFormat::Png)
            .expect("png");
        let t = Texture::decode(Path::new("g.png"), &png.into_inner()).expect("decode");
        assert!(matches!(t.texels, Texels::L8(_)));
        assert_eq!(t.bytes(), 3);
        assert!(!t.has_alpha());
        let rgba = Texture::from_rgba8(3, 1, [10, 128, 250].map(|v| [v, v, v, 255]).to_vec())
            .expect("texture");
        for space in [ColorSpace::Srgb, ColorSpace::Linear] {
            for x in 0..3 {
                assert_eq!(t.texel(x, 0, space), rgba.texel(x, 0, space));
            }
            for u in [0.0, 0.2, 0.5, 0.77, 1.3] {
                let uv = Vec2::new(u, 0.5);
                assert_eq!(t.sample(uv, space, false), rgba.sample(uv, space, false));
            }
        }
    }

    #[test]
    fn srgb_decode() {
        assert!(
            (srgb_to_linear(0.5) - 0.214).abs() < 5e-4,
            "{}",
            srgb_to_linear(0.5)
        );
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        assert_eq!(srgb_table()[128], srgb_to_linear(128.0 / 255.0));
        let t = Texture::from_rgba8(1, 1, vec![[128, 128, 128, 128]]).unwrap();
        let c = t.texel(0, 0, ColorSpace::Srgb);
        assert!((c.x - 0.2158).abs() < 1e-4, "{c}");
        assert_eq!(c.w, 128.0 / 255.0, "alpha stays linear");
        assert_eq!(t.texel(0, 0, ColorSpace::Linear).x, 128.0 / 255.0);
    }

    #[test]
    fn texel_centres_midpoints_wrap_and_v_flip() {
        let t = quad();
        let lin = ColorSpace::Linear;
        // Texel centres: u = 0.25 / 0.75; v = 0.75 is the top row (v = 0 is the bottom).
        assert_eq!(
            t.sample(Vec2::new(0.25, 0.75), lin, false),
            Vec4::new(1., 0., 0., 1.)
        );
        assert_eq!(
            t.sample(Vec2::new(0.75, 0.75), lin, false),
            Vec4::new(0., 1., 0., 1.)
        );
        assert_eq!(
            t.sample(Vec2::new(0.25, 0.25), lin, false),
            Vec4::new(0., 0., 1., 1.)
        );
        // Bilinear midpoint of the top row.
        assert_eq!(
            t.sample(Vec2::new(0.5, 0.75), lin, false),
            Vec4::new(0.5, 0.5, 0., 1.)
        );
        // Centre of the image: the mean of the four.
        assert_eq!(
            t.sample(Vec2::new(0.5, 0.5), lin, false),
            Vec4::new(0.5, 0.5, 0.5, 0.75)
        );
        // Repeat: one period further, same value; u = 0 is halfway between the last and the
        // first column.
        assert_eq!(
            t.sample(Vec2::new(1.25, -0.25), lin, false),
            t.sample(Vec2::new(0.25, 0.75), lin, false)
        );
        assert_eq!(
            t.sample(Vec2::new(0.0, 0.75), lin, false),
            Vec4::new(0.5, 0.5, 0., 1.)
        );
        // Clamp: u = 0 is the edge texel.
        assert_eq!(
            t.sample(Vec2::new(-3.0, 0.75), lin, true),
            Vec4::new(1., 0., 0., 1.)
        );
        // Non-finite coordinates do not panic.
        let _ = t.sample(Vec2::new(f32::NAN, f32::INFINITY), lin, false);
        let _ = t.sample(Vec2::new(1e30, -1e30), lin, true);
    }

    #[test]
    fn alpha_from_alpha_channel_or_luminance() {
        let a = TextureMap::alpha_map(quad(), MapOptions::default());
        assert_eq!(a.channel, Channel::Alpha);
        assert_eq!(a.scalar(Vec2::new(0.75, 0.25)), 0.0);
        assert_eq!(a.scalar(Vec2::new(0.25, 0.25)), 1.0);
        let mut grey = Texture::from_rgba8(1, 1, vec![[51, 51, 51, 255]]).unwrap();
        grey.has_alpha = false;
        let g = TextureMap::alpha_map(Arc::new(grey), MapOptions::default());
        assert_eq!(g.channel, Channel::Luminance);
        assert!((g.scalar(Vec2::splat(0.5)) - 0.2).abs() < 1e-6);
    }

    #[test]
    fn bump_gradient_of_a_ramp() {
        // Height rising 0.1 per texel along u, 8 texels: dh/du = 0.1 * 8 = 0.8; -bm 2 doubles.
        let texels: Vec<[u8; 4]> = (0..8u8)
            .map(|i| {
                let v = 25 * i + 10;
                [v, v, v, 255]
            })
            .collect();
        let t = Arc::new(Texture::from_rgba8(8, 1, texels).unwrap());
        let opts = MapOptions {
            bump_multiplier: 2.0,
            ..MapOptions::default()
        };
        let b = TextureMap::bump_map(t, opts).bump(Vec2::new(0.5, 0.5));
        let slope = 25.0 / 255.0 * 8.0;
        assert!((b.gradient.x - 2.0 * slope).abs() < 1e-4, "{b:?}");
        assert!(b.gradient.y.abs() < 1e-6, "{b:?}");
        assert!(
            (b.height - 2.0 * (85.0 + 110.0) / 2.0 / 255.0).abs() < 1e-5,
            "{b:?}"
        );
    }

    /// glTF's normal scale: `normalize((2 c - 1) * (s, s, 1))`. A texel of (192, 128, 192)
    /// decodes to about (0.506, 0.004, 0.506): 45 degrees off +z at scale 1, none at scale 0,
    /// atan(2) at scale 2.
    #[test]
    fn normal_scale_multiplies_x_and_y() {
        let t = Arc::new(Texture::from_rgba8(1, 1, vec![[192, 128, 192, 255]]).unwrap());
        let at = |s: f32| {
            let opts = MapOptions {
                bump_multiplier: s,
                ..MapOptions::default()
            };
            TextureMap::normal_map(t.clone(), opts).normal(Vec2::splat(0.5))
        };
        let d = |c: u8| 2.0 * f32::from(c) / 255.0 - 1.0;
        let (x, y, z) = (d(192), d(128), d(192));
        for s in [0.0f32, 0.5, 1.0, 2.0] {
            let want = Vec3::new(s * x, s * y, z).normalize();
            assert!((at(s) - want).abs().max_element() < 1e-6, "{s}: {}", at(s));
        }
        assert!((at(0.0) - Vec3::Z).abs().max_element() < 1e-6);
        assert!((at(2.0).x.atan2(at(2.0).z) - 2.0f32.atan()).abs() < 0.01);
    }

    #[test]
    fn normal_map_decodes_to_minus_one_one() {
        let t = Texture::from_rgba8(1, 1, vec![[128, 128, 255, 255]]).unwrap();
        let n = TextureMap::normal_map(Arc::new(t), MapOptions::default()).normal(Vec2::ZERO);
        assert!(
            (n - Vec3::new(0.0039, 0.0039, 1.0).normalize()).length() < 1e-3,
            "{n}"
        );
        let t = Texture::from_rgba8(1, 1, vec![[255, 128, 128, 255]]).unwrap();
        let n = TextureMap::normal_map(Arc::new(t), MapOptions::default()).normal(Vec2::ZERO);
        assert!(n.x > 0.99, "{n}");
    }

    #[test]
    fn scale_and_offset_transform_coordinates() {
        let m = TextureMap::color_map(
            quad(),
            MapOptions {
                scale: Vec2::new(2.0, 1.0),
                offset: Vec2::new(0.25, 0.0),
                ..MapOptions::default()
            },
        );
        assert_eq!(m.transform(Vec2::new(0.5, 0.5)), Vec2::new(1.25, 0.5));
        assert_eq!(m.color_space, ColorSpace::Srgb);
    }

    #[test]
    fn exr_bytes_decode_as_the_file_does() {
        let dir = std::env::temp_dir().join(format!("clustray-exr-texture-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.exr");
        let rgb = [[1.5f32, -0.25, 0.0], [0.5, 2.0, 1e-3]];
        crate::image_io::write_exr(&path, 1, 2, &[crate::image_io::ExrLayer::rgb("", &rgb)])
            .unwrap();
        let file = Texture::open(&path).unwrap();
        let sent = Texture::decode(&path, &std::fs::read(&path).unwrap()).unwrap();
        assert!(!file.has_alpha() && file.is_float());
        assert_eq!(format!("{file:?}"), format!("{sent:?}"));
        assert_eq!(
            file.texel(0, 1, ColorSpace::Linear),
            Vec4::new(0.5, 2.0, 1e-3, 1.0)
        );
        assert!(Texture::decode(&path, &[0x76, 0x2F, 0x31, 0x01, 0]).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
