//! Tests of `rayfile`.

use super::*;

fn sample() -> Vec<StoredRay> {
    (0..50)
        .map(|i| {
            let f = i as f32;
            StoredRay {
                org: [f * 0.1, -f, 1e-7 * f],
                tnear: 0.0,
                dir: [0.3, -0.2 + 0.01 * f, 1.0],
                tfar: if i % 3 == 0 { f32::INFINITY } else { 2.5 + f },
                label: match i % 5 {
                    0 => RayLabel::Camera,
                    1 => RayLabel::Bounce(1 + (i % 7) as u8),
                    2 => RayLabel::Shadow(2),
                    3 => RayLabel::Photon(1 + (i % 3) as u8),
                    _ => RayLabel::Unlabelled,
                },
                prev_len: if i % 5 == 0 { f32::NAN } else { 0.1 * f },
            }
        })
        .collect()
}

fn same(a: &[StoredRay], b: &[StoredRay]) -> bool {
    let bits = |r: &StoredRay| {
        let mut v: Vec<u32> = r
            .org
            .iter()
            .chain([&r.tnear])
            .chain(&r.dir)
            .chain([&r.tfar, &r.prev_len])
            .map(|x| x.to_bits())
            .collect();
        let (k, d) = r.label.to_bytes();
        v.push(k as u32 * 256 + d as u32);
        v
    };
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| bits(x) == bits(y))
}

#[test]
fn both_formats_round_trip_bit_for_bit_with_every_column_set() {
    let rays = sample();
    let p = Path::new("mem");
    for label in [false, true] {
        for prev_len in [false, true] {
            let columns = Columns { label, prev_len };
            let mut want = rays.clone();
            for r in &mut want {
                if !label {
                    r.label = RayLabel::Unlabelled;
                }
                if !prev_len {
                    r.prev_len = f32::NAN;
                }
            }
            let bin = encode_binary(&rays, columns);
            assert_eq!(
                bin.len(),
                HEADER_BYTES + rays.len() * columns.record_bytes()
            );
            let got = parse(&bin, p).unwrap();
            assert_eq!(got.columns, columns);
            assert!(same(&got.rays, &want), "binary {columns:?}");
            let txt = encode_text(&rays, columns);
            let got = parse(txt.as_bytes(), p).unwrap();
            assert!(same(&got.rays, &want), "text {columns:?}");
        }
    }
}

#[test]
fn labels_parse_and_print_alike() {
    for l in [
        RayLabel::Camera,
        RayLabel::Bounce(1),
        RayLabel::Bounce(255),
        RayLabel::Shadow(3),
        RayLabel::Photon(1),
        RayLabel::Photon(6),
    ] {
        assert_eq!(RayLabel::parse(&l.name()), Ok(l));
        let (k, d) = l.to_bytes();
        assert_eq!(RayLabel::from_bytes(k, d), Ok(l));
    }
    for bad in ["bounce0", "shadow", "bounce256", "photon0", "photon"] {
        let e = RayLabel::parse(bad).unwrap_err();
        assert_eq!(e, LabelError::BadDepth { label: bad.into() });
    }
    assert_eq!(
        RayLabel::parse("primary").unwrap_err().to_string(),
        "label 'primary' is not camera, bounceN, shadowN, photonN or empty"
    );
    assert_eq!(
        RayLabel::from_bytes(4, 0),
        Err(LabelError::MissingDepth { kind: 4 })
    );
    assert_eq!(
        RayLabel::from_bytes(2, 0),
        Err(LabelError::MissingDepth { kind: 2 })
    );
    assert_eq!(
        RayLabel::from_bytes(1, 3),
        Err(LabelError::DepthNotZero { kind: 1, depth: 3 })
    );
    assert_eq!(
        RayLabel::from_bytes(9, 1),
        Err(LabelError::UnknownKind { kind: 9 })
    );
}

/// Every malformed header or record gives an error at the right byte, never a panic.
#[test]
fn bad_binary_files_name_the_byte() {
    let p = Path::new("f.rays");
    let columns = Columns {
        label: true,
        prev_len: true,
    };
    let good = encode_binary(&sample(), columns);
    let rec = columns.record_bytes();
    let at = |e: RayFileError| e.offset as usize;
    // Every truncation point.
    for cut in 0..good.len() {
        let e = parse(&good[..cut], p).unwrap_err();
        if cut < 8 {
            assert_eq!(at(e), 0, "cut {cut}");
        } else {
            assert_eq!(at(e), cut, "cut {cut}");
        }
    }
    let mut long = good.clone();
    long.extend_from_slice(&[0; 3]);
    assert_eq!(at(parse(&long, p).unwrap_err()), good.len());
    let poke = |off: usize, bytes: &[u8]| {
        let mut b = good.clone();
        b[off..off + bytes.len()].copy_from_slice(bytes);
        parse(&b, p).unwrap_err()
    };
    assert_eq!(at(poke(0, b"CLRAYSTX")), 0);
    assert_eq!(at(poke(8, &2u32.to_le_bytes())), 8);
    assert_eq!(at(poke(12, &4u32.to_le_bytes())), 12);
    assert_eq!(at(poke(24, &36u32.to_le_bytes())), 24);
    assert_eq!(at(poke(28, &1u32.to_le_bytes())), 28);
    let e = poke(16, &u64::MAX.to_le_bytes());
    assert_eq!(at(e), 16);
    // Ray 7's direction y NaN, tnear negative, origin infinite, label bad, prev_len < 0.
    let r7 = HEADER_BYTES + 7 * rec;
    let e = poke(r7 + 20, &f32::NAN.to_le_bytes());
    assert_eq!(at(e.clone()), r7 + 20);
    assert!(
        e.message.contains("ray 7") && e.message.contains("direction y"),
        "{e}"
    );
    assert_eq!(at(poke(r7 + 12, &(-1f32).to_le_bytes())), r7 + 12);
    assert_eq!(at(poke(r7 + 8, &f32::INFINITY.to_le_bytes())), r7 + 8);
    assert_eq!(at(poke(r7 + 32, &[7, 1])), r7 + 32);
    assert_eq!(at(poke(r7 + 34, &[1])), r7 + 34);
    assert_eq!(at(poke(r7 + 36, &(-2f32).to_le_bytes())), r7 + 36);
    // Zero direction and tfar below tnear.
    let mut b = good.clone();
    for k in 0..3 {
        b[r7 + 16 + 4 * k..r7 + 20 + 4 * k].copy_from_slice(&0f32.to_le_bytes());
    }
    assert_eq!(at(parse(&b, p).unwrap_err()), r7 + 16);
    assert_eq!(at(poke(r7 + 28, &(-1f32).to_le_bytes())), r7 + 28);
    assert!(parse(b"hello", p).unwrap_err().message.contains("CLRAYSTR"));
}

#[test]
fn bad_text_files_name_line_and_byte() {
    let p = Path::new("f.csv");
    let head = "# clustray rays v1\nox,oy,oz,dx,dy,dz,tnear,tfar,label\n";
    let ok = format!("{head}0,0,0,0,0,1,0,inf,bounce1\n");
    assert_eq!(parse(ok.as_bytes(), p).unwrap().rays.len(), 1);
    let e = parse(format!("{head}0,0,0,0,x,1,0,inf,\n").as_bytes(), p).unwrap_err();
    assert_eq!((e.line, e.offset as usize), (Some(3), head.len() + 8));
    let e = parse(format!("{head}0,0,0,0,nan,1,0,inf,\n").as_bytes(), p).unwrap_err();
    assert_eq!((e.line, e.offset as usize), (Some(3), head.len() + 8));
    let e = parse(format!("{head}0,0,0,0,0,1,0,inf\n").as_bytes(), p).unwrap_err();
    assert_eq!(e.line, Some(3));
    let e = parse(format!("{head}0,0,0,0,0,1,0,inf,bounce\n").as_bytes(), p).unwrap_err();
    assert_eq!(e.offset as usize, head.len() + 18);
    let e = parse(b"# clustray rays v1\nox,oy,oz\n", p).unwrap_err();
    assert_eq!((e.line, e.offset), (Some(2), 19));
    let e = parse(b"# clustray rays v1\n", p).unwrap_err();
    assert!(e.message.contains("column header"), "{e}");
    let e = parse(
        b"# clustray rays v1\nox,oy,oz,dx,dy,dz,tnear,tfar\n\xff\n",
        p,
    )
    .unwrap_err();
    assert_eq!(e.offset, 48);
}

#[test]
fn writing_refuses_invalid_rays() {
    let mut rays = sample();
    rays[3].dir = [f32::NAN, 0.0, 1.0];
    let dir = std::env::temp_dir();
    let path = dir.join(format!("clustray-bad-{}.rays", std::process::id()));
    let e = write(&path, &rays, Columns::default(), Format::Binary).unwrap_err();
    assert!(e.to_string().contains("ray 3"), "{e}");
    assert!(!path.exists());
}

/// `validate` names the first bad ray, its field and the rule it breaks.
#[test]
fn validate_names_the_first_bad_ray_and_field() {
    let mut rays = sample();
    assert_eq!(validate(&rays), Ok(()));
    rays[7].tnear = -1.0;
    rays[9].dir = [0.0; 3];
    let e = validate(&rays).unwrap_err();
    assert_eq!((e.index, e.field), (7, "tnear"));
    assert_eq!(e.to_string(), "ray 7: tnear is -1, must be finite and >= 0");
}
