//! EXR and PNG output: exact round trips, `exrheader` compatibility, atomic writes.

use clustray::image_io::{
    read_exr, srgb_encode, temp_path_for, write_exr, write_exr_with, write_png, ExrChannels,
    ExrCompression, ExrLayer, ImageError,
};
use std::path::{Path, PathBuf};
use std::process::Command;

const W: u32 = 37; // not a multiple of the 16-line ZIP block, odd width
const H: u32 = 21;

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("clustray-exr-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Deterministic awkward values: negative, denormal, tiny, huge, zero, -0.
fn value(i: usize, k: usize) -> f32 {
    let specials = [
        0.0f32,
        -0.0,
        1.0,
        -1.0,
        0.5,
        1.0e-40, // denormal
        f32::MIN_POSITIVE,
        -3.5e-20,
        6.0e37,
        -f32::MAX,
        f32::MAX,
        65504.0,
        1.0e9,
        std::f32::consts::PI,
    ];
    if (i + k).is_multiple_of(5) {
        specials[(i / 5 + k) % specials.len()]
    } else {
        // a scrambled but finite value with all mantissa bits in use
        let bits = ((i as u32).wrapping_mul(2_654_435_761) ^ (k as u32).wrapping_mul(0x9E37_79B9))
            & 0x3FFF_FFFF;
        let v = f32::from_bits(bits | 0x3000_0000);
        if i.is_multiple_of(3) {
            -v
        } else {
            v
        }
    }
}

struct Layers {
    rgb: Vec<Vec<[f32; 3]>>,
    normal: Vec<[f32; 3]>,
    depth: Vec<f32>,
}

const RGB_LAYERS: [&str; 7] = [
    "", "direct", "specular", "indirect", "caustics", "albedo", "x",
];

fn make_layers() -> Layers {
    let n = (W * H) as usize;
    let rgb = (0..RGB_LAYERS.len())
        .map(|l| {
            (0..n)
                .map(|i| [0, 1, 2].map(|k| value(i, 3 * l + k)))
                .collect()
        })
        .collect();
    let normal = (0..n)
        .map(|i| [0, 1, 2].map(|k| value(i, 40 + k)))
        .collect();
    let depth = (0..n).map(|i| value(i, 50).abs()).collect();
    Layers { rgb, normal, depth }
}

fn layer_list(l: &Layers) -> Vec<ExrLayer<'_>> {
    let mut v: Vec<ExrLayer> = RGB_LAYERS[..6]
        .iter()
        .zip(&l.rgb)
        .map(|(name, d)| ExrLayer::rgb(name, d))
        .collect();
    v.push(ExrLayer::xyz("normal", &l.normal));
    v.push(ExrLayer::z("depth", &l.depth));
    v
}

fn expected_channels() -> Vec<String> {
    let mut names: Vec<String> = vec!["R".into(), "G".into(), "B".into()];
    for l in ["direct", "specular", "indirect", "caustics", "albedo"] {
        for c in ["R", "G", "B"] {
            names.push(format!("{l}.{c}"));
        }
    }
    for c in ["X", "Y", "Z"] {
        names.push(format!("normal.{c}"));
    }
    names.push("depth.Z".into());
    names.sort();
    names
}

fn assert_bits_equal(name: &str, got: &[f32], want: impl Iterator<Item = f32>) {
    let want: Vec<f32> = want.collect();
    assert_eq!(got.len(), want.len(), "{name}: length");
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(
            g.to_bits(),
            w.to_bits(),
            "{name}[{i}]: read {g:e}, wrote {w:e}"
        );
    }
}

fn check_roundtrip(path: &Path, l: &Layers, compression: ExrCompression) {
    let img = read_exr(path).unwrap();
    assert_eq!((img.width, img.height), (W, H));
    assert_eq!(img.compression, compression);
    let names: Vec<String> = img.channel_names().iter().map(|s| s.to_string()).collect();
    assert_eq!(names, expected_channels(), "channels sorted by name");
    for (li, lname) in RGB_LAYERS[..6].iter().enumerate() {
        for (k, c) in ["R", "G", "B"].iter().enumerate() {
            let full = if lname.is_empty() {
                c.to_string()
            } else {
                format!("{lname}.{c}")
            };
            let got = img.channel(&full).unwrap();
            assert_bits_equal(&full, got, l.rgb[li].iter().map(|p| p[k]));
        }
    }
    for (k, c) in ["X", "Y", "Z"].iter().enumerate() {
        let full = format!("normal.{c}");
        assert_bits_equal(
            &full,
            img.channel(&full).unwrap(),
            l.normal.iter().map(|p| p[k]),
        );
    }
    assert_bits_equal(
        "depth.Z",
        img.channel("depth.Z").unwrap(),
        l.depth.iter().copied(),
    );
}

#[test]
fn exr_multilayer_roundtrip_is_bit_exact_zip_and_piz() {
    let dir = tmpdir("roundtrip");
    let l = make_layers();
    let p = dir.join("zip.exr");
    write_exr(&p, W, H, &layer_list(&l)).unwrap();
    check_roundtrip(&p, &l, ExrCompression::Zip);
    let p = dir.join("piz.exr");
    write_exr_with(&p, W, H, &layer_list(&l), ExrCompression::Piz).unwrap();
    check_roundtrip(&p, &l, ExrCompression::Piz);
    // no temporary files left behind
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect();
    assert!(left.is_empty(), "temp files left: {left:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn exr_one_pixel_and_long_names() {
    let dir = tmpdir("tiny");
    let p = dir.join("one.exr");
    let long = "a_layer_name_longer_than_thirty_one_bytes";
    let d = [1.5f32];
    let rgb = [[-2.0f32, 0.25, 7.0]];
    write_exr(
        &p,
        1,
        1,
        &[
            ExrLayer::rgb("", &rgb),
            ExrLayer {
                name: long,
                channels: ExrChannels::Single("Y", &d),
            },
        ],
    )
    .unwrap();
    let img = read_exr(&p).unwrap();
    assert_eq!(img.channel("R"), Some(&[-2.0f32][..]));
    assert_eq!(img.channel("B"), Some(&[7.0f32][..]));
    assert_eq!(img.channel(&format!("{long}.Y")), Some(&[1.5f32][..]));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn exrheader_lists_all_channels_and_compression() {
    let dir = tmpdir("exrheader");
    let l = make_layers();
    let p = dir.join("layers.exr");
    write_exr(&p, W, H, &layer_list(&l)).unwrap();
    // The set-up (`make deps`) installs Debian's `openexr` tools: a missing one is a failure.
    let out = Command::new("exrheader")
        .arg(&p)
        .output()
        .unwrap_or_else(|e| panic!("running exrheader (Debian package openexr): {e}"));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "exrheader failed: {text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for name in expected_channels() {
        let needle = format!("{name}, 32-bit floating-point");
        assert!(
            text.contains(&needle),
            "exrheader output lacks '{needle}':\n{text}"
        );
    }
    assert!(
        text.contains("zip"),
        "compression not listed as zip:\n{text}"
    );
    assert!(
        text.contains("dataWindow (type box2i): (0 0) - (36 20)"),
        "data window:\n{text}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn writing_into_a_missing_directory_names_the_path_and_leaves_nothing() {
    let dir = tmpdir("missing");
    let target = dir.join("no/such/dir/out.exr");
    let l = make_layers();
    let err = write_exr(&target, W, H, &layer_list(&l)).unwrap_err();
    let msg = err.to_string();
    assert!(msg.starts_with(&target.display().to_string()), "{msg}");
    assert!(msg.contains("does not exist"), "{msg}");
    let png = dir.join("gone/out.png");
    let err = write_png(&png, 1, 1, &[[0.0; 3]]).unwrap_err();
    assert!(
        err.to_string().starts_with(&png.display().to_string()),
        "{err}"
    );
    assert!(!dir.join("no").exists() && !dir.join("gone").exists());
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn library_errors_carry_the_library_message_and_leave_no_temp_file() {
    let dir = tmpdir("liberr");
    // The temp file's name is occupied by a directory: the library cannot create it.
    let target = dir.join("blocked.exr");
    std::fs::create_dir(temp_path_for(&target)).unwrap();
    let rgb = vec![[0.5f32; 3]; 4];
    let err = write_exr(&target, 2, 2, &[ExrLayer::rgb("", &rgb)]).unwrap_err();
    match &err {
        ImageError::Exr { call, message, .. } => {
            assert_eq!(*call, "exr_start_write");
            assert!(!message.is_empty());
        }
        e => panic!("expected an OpenEXR error, got {e:?}"),
    }
    assert!(
        err.to_string().starts_with(&target.display().to_string()),
        "{err}"
    );
    assert!(!target.exists());
    std::fs::remove_dir(temp_path_for(&target)).unwrap();

    // Reading something that is not an EXR.
    let bogus = dir.join("bogus.exr");
    std::fs::write(&bogus, b"this is not an exr file").unwrap();
    let err = read_exr(&bogus).unwrap_err();
    assert!(
        matches!(
            err,
            ImageError::Exr {
                call: "exr_start_read",
                ..
            }
        ),
        "{err:?}"
    );
    assert!(
        err.to_string().starts_with(&bogus.display().to_string()),
        "{err}"
    );
    let err = read_exr(&dir.join("absent.exr")).unwrap_err();
    assert!(err.to_string().contains("absent.exr"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_arguments_are_rejected_before_touching_the_disk() {
    let dir = tmpdir("args");
    let p = dir.join("a.exr");
    let rgb = vec![[0.0f32; 3]; 5];
    let e = write_exr(&p, 2, 2, &[ExrLayer::rgb("", &rgb)]).unwrap_err();
    assert!(matches!(e, ImageError::Invalid { .. }), "{e:?}");
    let ok = vec![[0.0f32; 3]; 4];
    let e = write_exr(
        &p,
        2,
        2,
        &[ExrLayer::rgb("x", &ok), ExrLayer::rgb("x", &ok)],
    )
    .unwrap_err();
    assert!(e.to_string().contains("given twice"), "{e}");
    let e = write_exr(&p, 0, 2, &[ExrLayer::rgb("", &ok)]).unwrap_err();
    assert!(e.to_string().contains("empty"), "{e}");
    let e = write_exr_with(
        &p,
        2,
        2,
        &[ExrLayer::rgb("", &ok)],
        ExrCompression::Other(8),
    )
    .unwrap_err();
    assert!(e.to_string().contains("not lossless"), "{e}");
    let e = write_png(&dir.join("a.png"), 3, 1, &ok).unwrap_err();
    assert!(matches!(e, ImageError::Invalid { .. }), "{e:?}");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn overwriting_replaces_the_file_atomically() {
    let dir = tmpdir("overwrite");
    let p = dir.join("o.exr");
    let a = vec![[1.0f32; 3]; 4];
    let b = vec![[2.0f32; 3]; 4];
    write_exr(&p, 2, 2, &[ExrLayer::rgb("", &a)]).unwrap();
    write_exr(&p, 2, 2, &[ExrLayer::rgb("", &b)]).unwrap();
    assert_eq!(
        read_exr(&p).unwrap().channel("G").unwrap(),
        &[2.0f32; 4][..]
    );
    // A failing write leaves the previous file intact.
    let short = vec![[3.0f32; 3]; 3];
    assert!(write_exr(&p, 2, 2, &[ExrLayer::rgb("", &short)]).is_err());
    assert_eq!(
        read_exr(&p).unwrap().channel("G").unwrap(),
        &[2.0f32; 4][..]
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn srgb_encode_known_values() {
    assert_eq!(srgb_encode(0.0), 0);
    assert_eq!(srgb_encode(-1.0), 0);
    assert_eq!(srgb_encode(f32::NAN), 0);
    assert_eq!(srgb_encode(0.5), 188);
    assert_eq!(srgb_encode(1.0), 255);
    assert_eq!(srgb_encode(7.0), 255);
    assert_eq!(srgb_encode(f32::INFINITY), 255);
    // linear segment: 0.001 * 12.92 * 255 = 3.29
    assert_eq!(srgb_encode(0.001), 3);
    // 0.2140 is the linear value of sRGB 0.5 (127.5): rounds to 128
    assert_eq!(srgb_encode(0.214_041_14), 128);
    assert_eq!(srgb_encode(0.18), 118);
    // monotone over the whole range
    let mut prev = 0;
    for i in 0..=10_000 {
        let v = srgb_encode(i as f32 / 10_000.0);
        assert!(v >= prev);
        prev = v;
    }
}

#[test]
fn png_roundtrip_gives_srgb_codes() {
    let dir = tmpdir("png");
    let p = dir.join("img.png");
    let px = [
        [0.0, 0.5, 1.0],
        [0.18, 2.0, -1.0],
        [0.001, 0.214_041_14, f32::NAN],
        [1.0, 1.0, 1.0],
        [0.25, 0.75, 0.9],
        [0.0, 0.0, 0.0],
    ];
    write_png(&p, 3, 2, &px).unwrap();
    let img = image::open(&p).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (3, 2));
    let want: Vec<u8> = px.iter().flat_map(|p| p.map(srgb_encode)).collect();
    assert_eq!(img.as_raw(), &want);
    assert_eq!(&img.as_raw()[..9], &[0, 188, 255, 118, 255, 0, 3, 128, 0]);
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
    std::fs::remove_dir_all(&dir).unwrap();
}
