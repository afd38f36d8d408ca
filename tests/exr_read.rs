//! EXR reading: the default RGB(A) layer of files from our writer, from a minimal writer of
//! the file format written here by hand (half channels, no compression), and from OpenEXR's
//! own `exrmaketiled` (tiled, mip-mapped); broken files give errors that name them.

use clustray::image_io::{read_exr, read_exr_rgba, write_exr, ExrChannels, ExrLayer};
use std::path::{Path, PathBuf};
use std::process::Command;

fn tmpdir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("exr_read-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Values exactly representable in half precision: k / 64 for small k, and a few larger.
fn half_value(i: usize, ch: usize) -> f32 {
    let k = (i * 7 + ch * 13) % 97;
    if k.is_multiple_of(11) {
        (k as f32) * 4.0
    } else {
        k as f32 / 64.0
    }
}

/// Half-precision bits of a value that is exactly representable and normal (or zero).
fn to_half_bits(v: f32) -> u16 {
    if v == 0.0 {
        return 0;
    }
    let b = v.to_bits();
    let sign = ((b >> 16) & 0x8000) as u16;
    let exp = ((b >> 23) & 0xff) as i32 - 127 + 15;
    assert!((1..31).contains(&exp), "{v} is not a normal half");
    assert_eq!(b & 0x1fff, 0, "{v} is not exactly a half");
    sign | ((exp as u16) << 10) | ((b >> 13) & 0x3ff) as u16
}

/// Writes an uncompressed scanline EXR by hand, following the OpenEXR file layout: magic,
/// version, header attributes, offset table, one scanline per chunk. `channels` must be
/// sorted by name; each is (name, is_half, values).
fn write_minimal_exr(path: &Path, w: usize, h: usize, channels: &[(&str, bool, Vec<f32>)]) {
    fn attr(out: &mut Vec<u8>, name: &str, ty: &str, value: &[u8]) {
        out.extend_from_slice(name.as_bytes());
        out.push(0);
        out.extend_from_slice(ty.as_bytes());
        out.push(0);
        out.extend_from_slice(&(value.len() as i32).to_le_bytes());
        out.extend_from_slice(value);
    }
    let mut out = vec![0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0];
    let mut chlist = Vec::new();
    for (name, half, _) in channels {
        chlist.extend_from_slice(name.as_bytes());
        chlist.push(0);
        chlist.extend_from_slice(&(if *half { 1i32 } else { 2i32 }).to_le_bytes());
        chlist.extend_from_slice(&[0, 0, 0, 0]); // pLinear + reserved
        chlist.extend_from_slice(&1i32.to_le_bytes());
        chlist.extend_from_slice(&1i32.to_le_bytes());
    }
    chlist.push(0);
    attr(&mut out, "channels", "chlist", &chlist);
    attr(&mut out, "compression", "compression", &[0]);
    let mut bx = Vec::new();
    for v in [0i32, 0, w as i32 - 1, h as i32 - 1] {
        bx.extend_from_slice(&v.to_le_bytes());
    }
    attr(&mut out, "dataWindow", "box2i", &bx);
    attr(&mut out, "displayWindow", "box2i", &bx);
    attr(&mut out, "lineOrder", "lineOrder", &[0]);
    attr(&mut out, "pixelAspectRatio", "float", &1.0f32.to_le_bytes());
    let mut v2 = Vec::new();
    v2.extend_from_slice(&0.0f32.to_le_bytes());
    v2.extend_from_slice(&0.0f32.to_le_bytes());
    attr(&mut out, "screenWindowCenter", "v2f", &v2);
    attr(
        &mut out,
        "screenWindowWidth",
        "float",
        &1.0f32.to_le_bytes(),
    );
    out.push(0);
    let line_bytes: usize = channels
        .iter()
        .map(|(_, half, _)| if *half { 2 } else { 4 } * w)
        .sum();
    let table_start = out.len();
    let first_chunk = table_start + 8 * h;
    for y in 0..h {
        let off = (first_chunk + y * (8 + line_bytes)) as u64;
        out.extend_from_slice(&off.to_le_bytes());
    }
    for y in 0..h {
        out.extend_from_slice(&(y as i32).to_le_bytes());
        out.extend_from_slice(&(line_bytes as i32).to_le_bytes());
        for (_, half, values) in channels {
            for x in 0..w {
                let v = values[y * w + x];
                if *half {
                    out.extend_from_slice(&to_half_bits(v).to_le_bytes());
                } else {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
    }
    std::fs::write(path, out).unwrap();
}

/// Runs an OpenEXR command-line tool (Debian package `openexr`, installed by `make deps`, so
/// a missing tool fails the test) and returns its standard output.
fn tool(name: &str, args: &[&Path]) -> String {
    let o = Command::new(name)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("running {name} (Debian package openexr, `make deps`): {e}"));
    assert!(
        o.status.success(),
        "{name} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn rgb_values(w: usize, h: usize) -> Vec<[f32; 3]> {
    (0..w * h)
        .map(|i| [half_value(i, 0), half_value(i, 1), half_value(i, 2) * -1.5])
        .collect()
}

#[test]
fn rgba_from_our_writer_is_bit_exact_and_skips_other_layers() {
    let dir = tmpdir("ours");
    let (w, h) = (19usize, 23usize);
    let rgb = rgb_values(w, h);
    let alpha: Vec<f32> = (0..w * h).map(|i| (i % 5) as f32 * 0.25).collect();
    let other = vec![[7.0f32; 3]; w * h];
    let p = dir.join("rgba.exr");
    write_exr(
        &p,
        w as u32,
        h as u32,
        &[
            ExrLayer::rgb("", &rgb),
            ExrLayer {
                name: "",
                channels: ExrChannels::Single("A", &alpha),
            },
            ExrLayer::rgb("direct", &other),
        ],
    )
    .unwrap();
    let img = read_exr_rgba(&p).unwrap();
    assert_eq!((img.width, img.height), (w as u32, h as u32));
    for i in 0..w * h {
        let want = [rgb[i][0], rgb[i][1], rgb[i][2], alpha[i]];
        assert_eq!(
            img.data[i].map(f32::to_bits),
            want.map(f32::to_bits),
            "pixel {i}"
        );
    }
    // Without A: alpha 1.
    let p = dir.join("rgb.exr");
    write_exr(&p, w as u32, h as u32, &[ExrLayer::rgb("", &rgb)]).unwrap();
    let img = read_exr_rgba(&p).unwrap();
    assert!(img.data.iter().all(|px| px[3] == 1.0));
    assert_eq!(img.data[5][..3], rgb[5]);
}

#[test]
fn hand_written_half_file_reads_exactly() {
    let dir = tmpdir("half");
    let (w, h) = (13usize, 7usize);
    let rgb = rgb_values(w, h);
    let ch = |c: usize| rgb.iter().map(|p| p[c]).collect::<Vec<f32>>();
    let depth: Vec<f32> = (0..w * h).map(|i| i as f32 * 0.1).collect();
    let p = dir.join("half.exr");
    // Sorted by name, as the format requires: B, G, R, depth.Z.
    write_minimal_exr(
        &p,
        w,
        h,
        &[
            ("B", true, ch(2)),
            ("G", true, ch(1)),
            ("R", true, ch(0)),
            ("depth.Z", false, depth.clone()),
        ],
    );
    // OpenEXR's own tool accepts the file.
    let text = tool("exrheader", &[&p]);
    assert!(text.contains("16-bit floating-point"), "{text}");
    let img = read_exr_rgba(&p).unwrap();
    assert_eq!((img.width, img.height), (w as u32, h as u32));
    for (i, (got, want)) in img.data.iter().zip(&rgb).enumerate() {
        assert_eq!(*got, [want[0], want[1], want[2], 1.0], "pixel {i}");
    }
    let all = read_exr(&p).unwrap();
    assert_eq!(all.channel("depth.Z").unwrap(), &depth[..]);

    // A luminance-only file reads as grey.
    let p = dir.join("y.exr");
    write_minimal_exr(&p, w, h, &[("Y", true, ch(0))]);
    let img = read_exr_rgba(&p).unwrap();
    assert_eq!(img.data[3], [rgb[3][0], rgb[3][0], rgb[3][0], 1.0]);

    // No default layer: the error names the file and lists what it has.
    let p = dir.join("nocolour.exr");
    write_minimal_exr(&p, w, h, &[("depth.Z", false, depth)]);
    let e = read_exr_rgba(&p).unwrap_err().to_string();
    assert!(e.starts_with(&p.display().to_string()), "{e}");
    assert!(e.contains("depth.Z") && e.contains("R, G, B"), "{e}");
}

#[test]
fn tiled_and_mipmapped_files_from_exrmaketiled() {
    let dir = tmpdir("tiled");
    let (w, h) = (45usize, 30usize); // not multiples of the tile size
    let rgb: Vec<[f32; 3]> = (0..w * h)
        .map(|i| [i as f32 * 0.37, -(i as f32), 1.0 / (1.0 + i as f32)])
        .collect();
    let src = dir.join("scan.exr");
    write_exr(&src, w as u32, h as u32, &[ExrLayer::rgb("", &rgb)]).unwrap();
    let tiled = dir.join("tiled.exr");
    let mip = dir.join("mip.exr");
    let t = |s: &str| PathBuf::from(s);
    tool("exrmaketiled", &[&t("-t"), &t("16"), &t("8"), &src, &tiled]);
    tool(
        "exrmaketiled",
        &[&t("-m"), &t("-t"), &t("16"), &t("16"), &src, &mip],
    );
    for p in [&tiled, &mip] {
        let img = read_exr_rgba(p).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            (img.width, img.height),
            (w as u32, h as u32),
            "{}",
            p.display()
        );
        for (i, (got, want)) in img.data.iter().zip(&rgb).enumerate() {
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got[..3]), bits(want), "{} pixel {i}", p.display());
        }
    }
    // Half channels, tiled.
    let half = dir.join("half.exr");
    let hv = rgb_values(w, h);
    let ch = |c: usize| hv.iter().map(|p| p[c]).collect::<Vec<f32>>();
    write_minimal_exr(
        &half,
        w,
        h,
        &[("B", true, ch(2)), ("G", true, ch(1)), ("R", true, ch(0))],
    );
    let half_tiled = dir.join("half_tiled.exr");
    tool(
        "exrmaketiled",
        &[&t("-t"), &t("8"), &t("8"), &half, &half_tiled],
    );
    let img = read_exr_rgba(&half_tiled).unwrap();
    assert_eq!(img.data.len(), w * h);
    for (i, (got, want)) in img.data.iter().zip(&hv).enumerate() {
        assert_eq!(got[..3], *want, "pixel {i}");
    }
}

#[test]
fn truncated_and_foreign_files_give_errors_naming_them() {
    let dir = tmpdir("broken");
    let (w, h) = (16usize, 40usize);
    let rgb = rgb_values(w, h);
    let good = dir.join("good.exr");
    write_exr(&good, w as u32, h as u32, &[ExrLayer::rgb("", &rgb)]).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.join("cut.exr");
    let mut lens: Vec<usize> = (0..bytes.len()).step_by(37).collect();
    lens.extend([bytes.len() - 1, bytes.len() - 8, 4, 8]);
    for len in lens {
        std::fs::write(&cut, &bytes[..len]).unwrap();
        for r in [read_exr_rgba(&cut).map(|_| ()), read_exr(&cut).map(|_| ())] {
            let e = r.expect_err(&format!("a file cut to {len} bytes must not read"));
            assert!(
                e.to_string().starts_with(&cut.display().to_string()),
                "{len}: {e}"
            );
        }
    }
    // Damaged compressed data: an error or some image, never a panic.
    let hurt = dir.join("hurt.exr");
    for k in (bytes.len() / 2..bytes.len()).step_by(53) {
        let mut b = bytes.clone();
        b[k] ^= 0x5a;
        std::fs::write(&hurt, &b).unwrap();
        let _ = read_exr_rgba(&hurt);
    }
    // Not an EXR at all (a PNG), and a directory.
    let png = dir.join("pic.exr");
    clustray::image_io::write_png(&png, 2, 2, &[[0.5; 3]; 4]).unwrap();
    let e = read_exr_rgba(&png).unwrap_err().to_string();
    assert!(e.starts_with(&png.display().to_string()), "{e}");
    let e = read_exr_rgba(&dir).unwrap_err().to_string();
    assert!(e.starts_with(&dir.display().to_string()), "{e}");
}
