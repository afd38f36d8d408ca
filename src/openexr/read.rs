//! Reading EXR files: every channel ([`read_exr`]) or the RGBA of the default layer
//! ([`read_exr_rgba`]), scanline or tiled.

use super::*;
/// Largest image [`read_exr`] accepts, in f32 values over all channels read (4 GiB).
const MAX_READ_VALUES: u64 = 1 << 30;

/// Reads the first part of an EXR file (scanline or tiled; of a tiled file with mip or rip
/// levels, the full-resolution level): every channel converted to f32, whatever its type
/// (half, float or uint). Deep and sub-sampled files are refused with a clear error.
pub fn read_exr(path: &Path) -> Result<ExrImage, ImageError> {
    read_exr_channels(path, &|_| true)
}

/// An RGBA float image, the default (unnamed) layer of an EXR file, as read by
/// [`read_exr_rgba`].
#[derive(Clone, Debug, PartialEq)]
pub struct RgbaImage {
    /// Width of the data window.
    pub width: u32,
    /// Height of the data window.
    pub height: u32,
    /// `width * height` pixels, row-major, top row first: `[R, G, B, A]`.
    pub data: Vec<[f32; 4]>,
}

/// Reads the default layer of an EXR file as RGBA (see [`read_exr`] for the layouts read):
/// channels `R`, `G`, `B` and optionally `A` (1 where absent); a luminance-only file (`Y`, no
/// `R`/`G`/`B`) gives grey. Other layers are not decoded. A file without them is an error
/// that names the file and lists the channels it has.
pub fn read_exr_rgba(path: &Path) -> Result<RgbaImage, ImageError> {
    const WANTED: [&str; 5] = ["R", "G", "B", "A", "Y"];
    let img = read_exr_channels(path, &|name| WANTED.contains(&name))?;
    let n = img.width as usize * img.height as usize;
    let alpha = img.channel("A");
    let rgb = match (
        img.channel("R"),
        img.channel("G"),
        img.channel("B"),
        img.channel("Y"),
    ) {
        (Some(r), Some(g), Some(b), _) => [r, g, b],
        (None, None, None, Some(y)) => [y, y, y],
        _ => {
            return Err(ImageError::invalid(
                path,
                format!(
                    "no default R, G, B layer (channels: {})",
                    list_channel_names(path)?
                ),
            ))
        }
    };
    let data = (0..n)
        .map(|i| [rgb[0][i], rgb[1][i], rgb[2][i], alpha.map_or(1.0, |a| a[i])])
        .collect();
    Ok(RgbaImage {
        width: img.width,
        height: img.height,
        data,
    })
}

/// True if the first part of `path` has a channel named `name` (reads the header only).
pub fn exr_has_channel(path: &Path, name: &str) -> Result<bool, ImageError> {
    let img = read_exr_channels(path, &|_| false)?;
    Ok(img.channel_names().contains(&name))
}

/// The channel names of `path` (first part), comma-separated, for messages; reads the
/// header only.
fn list_channel_names(path: &Path) -> Result<String, ImageError> {
    let img = read_exr_channels(path, &|_| false)?;
    let names = img.channel_names();
    Ok(if names.is_empty() {
        "none".to_string()
    } else {
        names.join(", ")
    })
}

/// Where one chunk's pixels go in the image: first pixel (relative to the data window) and
/// size.
#[derive(Clone, Copy, Debug)]
struct ChunkPlace {
    x0: usize,
    y0: usize,
    w: usize,
    h: usize,
}

/// [`read_exr`] keeping only the channels for which `keep` is true (the others are listed
/// with empty data).
fn read_exr_channels(path: &Path, keep: &dyn Fn(&str) -> bool) -> Result<ExrImage, ImageError> {
    let cpath = path_cstring(path)?;
    let init = initializer();
    let _ = take_last_message();
    let mut ctx = Context {
        ctxt: std::ptr::null_mut(),
    };
    // SAFETY: `cpath` and `init` outlive the call; the context is owned by the guard.
    let rv = unsafe { ffi::exr_start_read(&mut ctx.ctxt, cpath.as_ptr(), &init) };
    check(path, "exr_start_read", rv)?;
    let c = ctx.ctxt;

    let mut count: c_int = 0;
    // SAFETY: valid context, valid out pointer.
    check(path, "exr_get_count", unsafe {
        ffi::exr_get_count(c, &mut count)
    })?;
    if count < 1 {
        return Err(ImageError::invalid(path, "file has no parts"));
    }
    let part: c_int = 0;
    let mut storage: ffi::exr_storage_t = 0;
    // SAFETY: valid context, part 0 exists, valid out pointer.
    check(path, "exr_get_storage", unsafe {
        ffi::exr_get_storage(c, part, &mut storage)
    })?;
    let tiled = match storage {
        ffi::exr_storage_t_EXR_STORAGE_SCANLINE => false,
        ffi::exr_storage_t_EXR_STORAGE_TILED => true,
        _ => {
            return Err(ImageError::invalid(
                path,
                "deep EXR files cannot be read (only scanline and tiled images)",
            ))
        }
    };
    let mut dw = ffi::exr_attr_box2i_t::default();
    // SAFETY: as above.
    check(path, "exr_get_data_window", unsafe {
        ffi::exr_get_data_window(c, part, &mut dw)
    })?;
    // SAFETY: the box2i fields are plain i32 pairs; the union's arr view is always valid.
    let (min, max) = unsafe { (dw.min.__bindgen_anon_1.arr, dw.max.__bindgen_anon_1.arr) };
    let width = i64::from(max[0]) - i64::from(min[0]) + 1;
    let height = i64::from(max[1]) - i64::from(min[1]) + 1;
    if width <= 0 || height <= 0 || width > u32::MAX as i64 || height > u32::MAX as i64 {
        return Err(ImageError::invalid(
            path,
            format!("invalid data window {min:?}..{max:?}"),
        ));
    }
    let mut ctype: ffi::exr_compression_t = 0;
    // SAFETY: as above.
    check(path, "exr_get_compression", unsafe {
        ffi::exr_get_compression(c, part, &mut ctype)
    })?;
    let mut chlist: *const ffi::exr_attr_chlist_t = std::ptr::null();
    // SAFETY: as above; the list is owned by the context.
    check(path, "exr_get_channels", unsafe {
        ffi::exr_get_channels(c, part, &mut chlist)
    })?;
    if chlist.is_null() {
        return Err(ImageError::invalid(path, "file has no channel list"));
    }
    // SAFETY: non-null pointer to the context's channel list, valid while `ctx` lives.
    let list = unsafe { &*chlist };
    let nch = usize::try_from(list.num_channels).unwrap_or(0);
    let entries: &[ffi::exr_attr_chlist_entry_t] = if nch == 0 || list.entries.is_null() {
        &[]
    } else {
        // SAFETY: `entries` holds `num_channels` initialised entries owned by the context.
        unsafe { std::slice::from_raw_parts(list.entries, nch) }
    };
    let (w, h) = (width as usize, height as usize);
    if w > i32::MAX as usize / 4 {
        return Err(ImageError::invalid(
            path,
            format!("image width {w} is too large to read"),
        ));
    }
    let mut channels = Vec::with_capacity(entries.len());
    let mut kept: Vec<bool> = Vec::with_capacity(entries.len());
    for e in entries {
        let len = usize::try_from(e.name.length).unwrap_or(0);
        let name = if e.name.str_.is_null() || len == 0 {
            String::new()
        } else {
            // SAFETY: the attribute string holds `length` bytes at `str_`.
            let bytes = unsafe { std::slice::from_raw_parts(e.name.str_.cast::<u8>(), len) };
            String::from_utf8_lossy(bytes).into_owned()
        };
        let wanted = keep(&name);
        if wanted && (e.x_sampling != 1 || e.y_sampling != 1) {
            return Err(ImageError::invalid(
                path,
                format!("channel '{name}' is sub-sampled; not supported"),
            ));
        }
        kept.push(wanted);
        channels.push(ExrChannel {
            name,
            data: Vec::new(),
        });
    }
    let n_kept = kept.iter().filter(|&&k| k).count() as u64;
    if (w as u64) * (h as u64) * n_kept > MAX_READ_VALUES {
        return Err(ImageError::invalid(
            path,
            format!("image {w}x{h} with {n_kept} channels is too large to read"),
        ));
    }
    for (ch, &k) in channels.iter_mut().zip(&kept) {
        if k {
            ch.data = vec![0.0; w * h];
        }
    }

    if n_kept > 0 {
        let mut reader = ChunkReader {
            path,
            ctxt: c,
            part,
            dec: Decoder {
                ctxt: c,
                pipe: Box::default(),
                initialized: false,
            },
            routines_chosen: false,
            scratch: vec![Vec::new(); channels.len()],
            channels: &mut channels,
            width: w,
            height: h,
        };
        if tiled {
            reader.read_tiles()?;
        } else {
            reader.read_scanlines(i64::from(min[1]), i64::from(max[1]))?;
        }
    }
    ctx.finish(path)?;
    Ok(ExrImage {
        width: width as u32,
        height: height as u32,
        compression: ExrCompression::from_raw(ctype),
        channels,
    })
}

/// Decodes the chunks of part `part` into `channels` (those with data; the others are
/// skipped by the decoder).
struct ChunkReader<'a> {
    path: &'a Path,
    ctxt: ffi::exr_context_t,
    part: c_int,
    dec: Decoder,
    routines_chosen: bool,
    channels: &'a mut [ExrChannel],
    /// Per channel not wanted: one chunk's worth of room to decode it into and drop.
    /// (OpenEXRCore 3.1 is meant to skip channels whose pointer is null, but crashes on some
    /// uncompressed files when it is asked to.)
    scratch: Vec<Vec<f32>>,
    width: usize,
    height: usize,
}

impl ChunkReader<'_> {
    fn corrupt(&self, what: String) -> ImageError {
        ImageError::invalid(self.path, what)
    }

    /// Reads every scanline chunk of the data window rows `ymin..=ymax`.
    fn read_scanlines(&mut self, ymin: i64, ymax: i64) -> Result<(), ImageError> {
        let mut y = ymin;
        while y <= ymax {
            let mut cinfo = ffi::exr_chunk_info_t::default();
            // SAFETY: valid read context and part; valid out pointer; y inside the data
            // window.
            let rv = unsafe {
                ffi::exr_read_scanline_chunk_info(self.ctxt, self.part, y as c_int, &mut cinfo)
            };
            check(self.path, "exr_read_scanline_chunk_info", rv)?;
            let row0 = i64::from(cinfo.start_y) - ymin;
            let rows = i64::from(cinfo.height);
            if rows <= 0 || row0 < 0 || row0 + rows > self.height as i64 || row0 > y - ymin {
                return Err(self.corrupt(format!("corrupt chunk table near row {y}")));
            }
            let place = ChunkPlace {
                x0: 0,
                y0: row0 as usize,
                w: self.width,
                h: rows as usize,
            };
            self.decode(&cinfo, place)?;
            y = i64::from(cinfo.start_y) + rows;
        }
        Ok(())
    }

    /// Reads every tile of the full-resolution level (0, 0).
    fn read_tiles(&mut self) -> Result<(), ImageError> {
        let (c, part) = (self.ctxt, self.part);
        let (mut tw, mut th) = (0i32, 0i32);
        // SAFETY: valid context, tiled part, valid out pointers.
        check(self.path, "exr_get_tile_sizes", unsafe {
            ffi::exr_get_tile_sizes(c, part, 0, 0, &mut tw, &mut th)
        })?;
        let (mut lw, mut lh) = (0i32, 0i32);
        // SAFETY: as above.
        check(self.path, "exr_get_level_sizes", unsafe {
            ffi::exr_get_level_sizes(c, part, 0, 0, &mut lw, &mut lh)
        })?;
        if tw <= 0 || th <= 0 || lw as i64 != self.width as i64 || lh as i64 != self.height as i64 {
            return Err(self.corrupt(format!(
                "invalid tiling: tiles {tw}x{th}, level 0 {lw}x{lh}, data window {}x{}",
                self.width, self.height
            )));
        }
        let (tw, th) = (tw as usize, th as usize);
        let (nx, ny) = (self.width.div_ceil(tw), self.height.div_ceil(th));
        for ty in 0..ny {
            for tx in 0..nx {
                let mut cinfo = ffi::exr_chunk_info_t::default();
                // SAFETY: valid context and part; the tile indices lie inside level 0 (they fit
                // in i32: at most width / 1 tiles); valid out pointer.
                let rv = unsafe {
                    ffi::exr_read_tile_chunk_info(
                        c,
                        part,
                        tx as c_int,
                        ty as c_int,
                        0,
                        0,
                        &mut cinfo,
                    )
                };
                check(self.path, "exr_read_tile_chunk_info", rv)?;
                let place = ChunkPlace {
                    x0: tx * tw,
                    y0: ty * th,
                    w: tw.min(self.width - tx * tw),
                    h: th.min(self.height - ty * th),
                };
                if cinfo.width as i64 != place.w as i64 || cinfo.height as i64 != place.h as i64 {
                    return Err(self.corrupt(format!(
                        "tile ({tx}, {ty}) is {}x{}, expected {}x{}",
                        cinfo.width, cinfo.height, place.w, place.h
                    )));
                }
                self.decode(&cinfo, place)?;
            }
        }
        Ok(())
    }

    /// Decodes one chunk whose pixels go to `place`.
    fn decode(
        &mut self,
        cinfo: &ffi::exr_chunk_info_t,
        place: ChunkPlace,
    ) -> Result<(), ImageError> {
        let (c, part) = (self.ctxt, self.part);
        if place.x0 + place.w > self.width || place.y0 + place.h > self.height {
            return Err(self.corrupt(format!(
                "chunk at ({}, {}) of {}x{} lies outside the image",
                place.x0, place.y0, place.w, place.h
            )));
        }
        let rv = if self.dec.initialized {
            // SAFETY: pipeline initialised on this context and part.
            unsafe { ffi::exr_decoding_update(c, part, cinfo, &mut *self.dec.pipe) }
        } else {
            // SAFETY: fresh, zeroed pipeline; destroyed by the guard once initialised.
            let rv = unsafe { ffi::exr_decoding_initialize(c, part, cinfo, &mut *self.dec.pipe) };
            self.dec.initialized = rv == 0;
            rv
        };
        check(self.path, "exr_decoding_initialize/update", rv)?;
        let n = usize::try_from(self.dec.pipe.channel_count).unwrap_or(0);
        if n > 0 && !self.dec.pipe.channels.is_null() {
            // SAFETY: the library allocated `channel_count` entries at `channels`; they are
            // only accessed through this slice until the next library call on the pipeline.
            let infos = unsafe { std::slice::from_raw_parts_mut(self.dec.pipe.channels, n) };
            for info in infos.iter_mut() {
                // SAFETY: the channel name points into the context's channel list.
                let name = unsafe { CStr::from_ptr(info.channel_name) }.to_string_lossy();
                let Some(k) = self.channels.iter().position(|ch| ch.name == name) else {
                    return Err(ImageError::invalid(
                        self.path,
                        format!("decoder names unknown channel {name}"),
                    ));
                };
                if info.height as i64 != place.h as i64 || info.width as i64 != place.w as i64 {
                    return Err(ImageError::invalid(
                        self.path,
                        format!("channel '{name}' has an unexpected chunk size"),
                    ));
                }
                let (ptr, line) = if self.channels[k].data.is_empty() {
                    // Not wanted: decoded into scratch room of exactly one chunk.
                    let room = &mut self.scratch[k];
                    if room.len() < place.w * place.h {
                        room.resize(place.w * place.h, 0.0);
                    }
                    (room.as_mut_ptr().cast::<u8>(), place.w)
                } else {
                    let start = place.y0 * self.width + place.x0;
                    let dst = &mut self.channels[k].data;
                    (dst[start..].as_mut_ptr().cast::<u8>(), self.width)
                };
                info.user_bytes_per_element = 4;
                info.user_data_type = ffi::exr_pixel_type_t_EXR_PIXEL_FLOAT as u16;
                info.user_pixel_stride = 4;
                info.user_line_stride = (4 * line) as i32;
                info.__bindgen_anon_1.decode_to_ptr = ptr;
            }
        }
        if !self.routines_chosen {
            // SAFETY: initialised pipeline with all destination pointers set.
            let rv =
                unsafe { ffi::exr_decoding_choose_default_routines(c, part, &mut *self.dec.pipe) };
            check(self.path, "exr_decoding_choose_default_routines", rv)?;
            self.routines_chosen = true;
        }
        // SAFETY: the pipeline writes `place.h` rows of `place.w` f32 values per channel at the
        // pointers set above. Wanted channels: rows `width` values apart; the check at the top
        // keeps the last one, (y0 + h - 1) * width + x0 + w - 1, inside each `width * height`
        // buffer. Others: rows `place.w` apart in scratch room of at least `w * h` values.
        let rv = unsafe { ffi::exr_decoding_run(c, part, &mut *self.dec.pipe) };
        check(self.path, "exr_decoding_run", rv)?;
        Ok(())
    }
}
