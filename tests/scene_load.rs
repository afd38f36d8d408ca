//! Hostile scene input: every case of the corpus in `tests/data/bad/` (and a few generated
//! ones that must be binary or UTF-16) with its exact outcome, strict and lenient.

use clustray::scene::{
    load_obj, LoadOptions, Scene, SceneError, SidecarError, Warning, WarningKind,
};
use glam::Vec3;
use std::path::{Path, PathBuf};

fn bad(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/bad")
        .join(name)
}

fn strict(name: &str) -> Result<Scene, SceneError> {
    load_obj(&bad(name), &LoadOptions::default())
}

fn lenient(name: &str) -> Result<Scene, SceneError> {
    load_obj(
        &bad(name),
        &LoadOptions {
            lenient: true,
            ..Default::default()
        },
    )
}

fn load_path(path: &Path, lenient: bool) -> Result<Scene, SceneError> {
    load_obj(
        path,
        &LoadOptions {
            lenient,
            ..Default::default()
        },
    )
}

/// Asserts a parse error at `line` whose message contains `needle`, and that the message
/// begins with `path:line:`.
#[track_caller]
fn assert_parse_error(r: Result<Scene, SceneError>, path: &Path, line: usize, needle: &str) {
    match r {
        Err(e @ SceneError::Parse(_)) => {
            assert_eq!(e.line(), Some(line), "{e}");
            let msg = e.to_string();
            let prefix = format!("{}:{line}: ", path.display());
            assert!(
                msg.starts_with(&prefix),
                "'{msg}' should start with '{prefix}'"
            );
            assert!(msg.contains(needle), "'{msg}' should contain '{needle}'");
        }
        Err(e) => panic!("expected a parse error at line {line}, got {e:?}"),
        Ok(s) => panic!(
            "expected a parse error at line {line}, loaded {} triangles",
            s.mesh.triangle_count()
        ),
    }
}

#[track_caller]
fn assert_empty(r: Result<Scene, SceneError>, path: &Path, needle: &str) {
    match r {
        Err(e @ SceneError::Empty { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.starts_with(&format!("{}: no triangles", path.display())),
                "{msg}"
            );
            assert!(msg.contains(needle), "'{msg}' should contain '{needle}'");
        }
        Err(e) => panic!("expected 'no triangles', got {e:?}"),
        Ok(s) => panic!("expected 'no triangles', got {}", s.mesh.triangle_count()),
    }
}

/// The warnings other than the "no light" one (most corpus files have no emitter).
fn warnings(s: &Scene) -> Vec<&Warning> {
    s.warnings
        .iter()
        .filter(|w| w.kind != WarningKind::NoLight)
        .collect()
}

/// Kind, file and line of each warning of `w`.
fn kinds(w: &[&Warning]) -> Vec<(WarningKind, PathBuf, Option<usize>)> {
    w.iter().map(|w| (w.kind, w.file.clone(), w.line)).collect()
}

/// Asserts that the scene has one warning (besides "no light"), of `kind`, about `file` at
/// `line`, whose message contains `needle`.
#[track_caller]
fn assert_one_warning(
    s: &Scene,
    kind: WarningKind,
    file: &Path,
    line: Option<usize>,
    needle: &str,
) {
    let w = warnings(s);
    assert_eq!(kinds(&w), [(kind, file.to_path_buf(), line)], "{w:#?}");
    assert!(
        w[0].message.contains(needle),
        "'{}' should contain '{needle}'",
        w[0]
    );
}

/// [`assert_parse_error`] of the strict load of `name`.
#[track_caller]
fn assert_strict_error(name: &str, line: usize, needle: &str) {
    assert_parse_error(strict(name), &bad(name), line, needle);
}

/// Loads `name` with `load` ([`strict`] or [`lenient`]), asserts that it has `triangles`
/// triangles and [`assert_one_warning`] of `kind` about it at `line` containing `needle`.
#[track_caller]
fn loads_with_one_warning(
    load: fn(&str) -> Result<Scene, SceneError>,
    name: &str,
    triangles: usize,
    kind: WarningKind,
    line: usize,
    needle: &str,
) -> Scene {
    let s = loaded(load, name, triangles);
    assert_one_warning(&s, kind, &bad(name), Some(line), needle);
    s
}

/// Loads `name` with `load` ([`strict`] or [`lenient`]) and asserts that it has `triangles`
/// triangles.
#[track_caller]
fn loaded(load: fn(&str) -> Result<Scene, SceneError>, name: &str, triangles: usize) -> Scene {
    let s = load(name).unwrap();
    assert_eq!(s.mesh.triangle_count(), triangles);
    s
}

/// The diffuse colour of each triangle's material.
fn triangle_diffuse(s: &Scene) -> Vec<Vec3> {
    s.mesh
        .material_ids
        .iter()
        .map(|&m| s.materials[m as usize].diffuse)
        .collect()
}

fn total_area(s: &Scene) -> f32 {
    (0..s.mesh.triangle_count())
        .map(|t| s.mesh.triangle_area(t))
        .sum()
}

fn normal(s: &Scene, t: usize) -> Vec3 {
    let [a, b, c] = s.mesh.triangle(t);
    (b - a).cross(c - a).normalize()
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("clustray-scene-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

// ---------------------------------------------------------------------------------------------
// Empty, truncated, garbage, encodings

#[test]
fn empty_file_has_no_triangles() {
    for f in [strict, lenient] {
        for name in ["empty.obj", "comments_only.obj", "vertices_only.obj"] {
            assert_empty(f(name), &bad(name), "no faces");
        }
    }
}

#[test]
fn truncated_last_line_is_reported() {
    assert_strict_error("truncated.obj", 5, "may be truncated");
    loads_with_one_warning(
        lenient,
        "truncated.obj",
        1,
        WarningKind::BadVertex,
        5,
        "truncated",
    );
}

#[test]
fn binary_garbage_is_an_error_at_its_first_line() {
    let dir = tmpdir("binary");
    let p = dir.join("garbage.obj");
    // A deterministic pseudo-random blob with NUL bytes, like a renamed binary file.
    let mut x: u32 = 12345;
    let blob: Vec<u8> = (0..4096)
        .map(|_| {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (x >> 16) as u8
        })
        .collect();
    std::fs::write(&p, &blob).unwrap();
    let first_bad = blob
        .split(|&b| b == b'\n')
        .position(|l| {
            l.iter()
                .any(|&b| b < 0x20 && b != b'\t' && b != b'\r' || b == 0x7F)
        })
        .unwrap()
        + 1;
    assert_parse_error(load_path(&p, false), &p, first_bad, "binary data");
    assert!(load_path(&p, true).is_err());

    // One garbage line in an otherwise good file: strict error, lenient keeps the rest.
    let q = dir.join("one_garbage_line.obj");
    std::fs::write(
        &q,
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\n\x00\x01\x02\xff\xfe garbage\nf 1 2 3\n",
    )
    .unwrap();
    assert_parse_error(
        load_path(&q, false),
        &q,
        4,
        "binary data (byte 0x00 at column 1)",
    );
    let s = load_path(&q, true).unwrap();
    assert_eq!(s.mesh.triangle_count(), 1);
    assert_one_warning(&s, WarningKind::BinaryData, &q, Some(4), "");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn utf16_and_utf32_are_refused_with_advice() {
    let dir = tmpdir("utf16");
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    let le: Vec<u8> = text.encode_utf16().flat_map(u16::to_le_bytes).collect();
    let be: Vec<u8> = text.encode_utf16().flat_map(u16::to_be_bytes).collect();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "le_bom.obj",
            [&[0xFF, 0xFE][..], &le].concat(),
            "UTF-16 encoded",
        ),
        (
            "be_bom.obj",
            [&[0xFE, 0xFF][..], &be].concat(),
            "UTF-16 encoded",
        ),
        (
            "le_nobom.obj",
            le.clone(),
            "UTF-16 encoded (no byte-order mark)",
        ),
        (
            "be_nobom.obj",
            be.clone(),
            "UTF-16 encoded (no byte-order mark)",
        ),
        (
            "utf32.obj",
            [&[0xFF, 0xFE, 0, 0][..], &[b'v', 0, 0, 0]].concat(),
            "UTF-32 encoded",
        ),
    ];
    for (name, bytes, needle) in cases {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        for len in [false, true] {
            match load_path(&p, len) {
                Err(e @ SceneError::Encoding { .. }) => {
                    let m = e.to_string();
                    assert!(m.starts_with(&format!("{}: {needle}", p.display())), "{m}");
                    assert!(m.contains("convert to UTF-8"), "{m}");
                }
                r => panic!("{name}: expected an encoding error, got {r:?}"),
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn latin1_bytes_in_comments_and_names_are_fine() {
    loads_with_one_warning(strict, "latin1.obj", 1, WarningKind::NotUtf8, 1, "2 lines");
}

#[test]
fn line_endings_bom_comments_and_syntax_variants() {
    for name in ["crlf.obj", "cr_only.obj", "utf8_bom.obj"] {
        let s = strict(name).unwrap();
        assert_eq!(s.mesh.triangle_count(), 1, "{name}");
        assert!(warnings(&s).is_empty(), "{name}: {:?}", s.warnings);
    }
    // trailing comments, w, vertex colours, one-value vt, v/vt/vn, line continuation
    let s = loaded(strict, "syntax_variants.obj", 2);
    assert!(warnings(&s).is_empty(), "{:?}", s.warnings);
    let mut ys: Vec<f32> = s.mesh.positions.iter().map(|p| p[1]).collect();
    ys.sort_by(f32::total_cmp);
    // `v 0 2 0 2` is divided by w = 2
    assert_eq!(ys.last(), Some(&1.0));
}

// ---------------------------------------------------------------------------------------------
// Indices

#[test]
fn out_of_range_index_strict_error_lenient_drops_the_face() {
    assert_strict_error(
        "index_out_of_range.obj",
        6,
        "vertex index 9 out of range (4 defined before this line)",
    );
    loads_with_one_warning(
        lenient,
        "index_out_of_range.obj",
        2,
        WarningKind::IndexOutOfRange,
        6,
        "",
    );
}

#[test]
fn zero_index_strict_error_lenient_drops_the_face() {
    assert_strict_error(
        "index_zero.obj",
        4,
        "vertex index 0 (OBJ indices start at 1)",
    );
    loads_with_one_warning(lenient, "index_zero.obj", 1, WarningKind::IndexZero, 4, "");
}

#[test]
fn negative_relative_indices_work() {
    let s = loaded(strict, "negative_indices.obj", 2);
    assert!(warnings(&s).is_empty());
    let t0 = s.mesh.triangle(0);
    let t1 = s.mesh.triangle(1);
    assert_eq!(t0, [Vec3::ZERO, Vec3::X, Vec3::Y]);
    assert_eq!(
        t1,
        [
            Vec3::new(5.0, 0.0, 0.0),
            Vec3::new(6.0, 0.0, 0.0),
            Vec3::new(5.0, 1.0, 0.0)
        ]
    );
}

#[test]
fn relative_and_huge_indices_out_of_range_never_panic() {
    // tobj would index with wrapped-around values here (overflow panic in debug builds).
    assert_strict_error(
        "negative_index_out_of_range.obj",
        4,
        "vertex index -9 out of range (3 defined before this line)",
    );
    assert_strict_error(
        "texcoord_index_out_of_range.obj",
        5,
        "texture coordinate index -99 out of range in '1/-99'",
    );
    assert_strict_error(
        "normal_index_huge.obj",
        5,
        "normal index 6148914691236517206 out of range",
    );
    for name in [
        "negative_index_out_of_range.obj",
        "texcoord_index_out_of_range.obj",
        "normal_index_huge.obj",
    ] {
        assert_empty(
            lenient(name),
            &bad(name),
            "every face was skipped as bad (1 face)",
        );
    }
}

#[test]
fn malformed_face_vertex() {
    assert_strict_error("bad_face_token.obj", 4, "bad face vertex '1/1/1/1'");
}

#[test]
fn faces_with_fewer_than_three_vertices_are_ignored_with_a_warning() {
    loads_with_one_warning(
        strict,
        "short_faces.obj",
        1,
        WarningKind::ShortFace,
        4,
        "(lines 4, 5)",
    );
}

// ---------------------------------------------------------------------------------------------
// Polygons

#[test]
fn convex_quad_gives_two_triangles() {
    let s = loaded(strict, "quad.obj", 2);
    assert_eq!(total_area(&s), 2.0);
    for t in 0..2 {
        assert!(normal(&s, t).abs_diff_eq(Vec3::Z, 1e-6));
    }
}

#[test]
fn concave_polygons_are_ear_clipped_not_fanned() {
    // Dart of area 6: a fan from the first vertex would give areas 2 + 8 with one triangle
    // flipped; the correct triangulation has area 6 and both normals +z.
    let s = loaded(strict, "concave_quad.obj", 2);
    assert_eq!(total_area(&s), 6.0);
    for t in 0..2 {
        assert!(normal(&s, t).abs_diff_eq(Vec3::Z, 1e-6), "triangle {t}");
    }
    // L-shaped hexagon of area 3 whose first vertex is the reflex one.
    let s = loaded(strict, "concave_hexagon.obj", 4);
    assert_eq!(total_area(&s), 3.0);
    for t in 0..4 {
        assert!(normal(&s, t).abs_diff_eq(Vec3::Z, 1e-6), "triangle {t}");
    }
    assert!(warnings(&s).is_empty());
}

#[test]
fn self_intersecting_polygon_is_fanned_with_a_warning() {
    loads_with_one_warning(
        strict,
        "self_intersecting.obj",
        2,
        WarningKind::FanTriangulation,
        6,
        "self-intersecting polygon with 4 vertices",
    );
}

#[test]
fn lines_and_points_only_is_an_error_and_polylines_never_become_triangles() {
    for f in [strict, lenient] {
        assert_empty(
            f("lines_points_only.obj"),
            &bad("lines_points_only.obj"),
            "only lines and points (4), no faces",
        );
    }
    // tobj alone would turn `l 1 2 3 4` into two triangles.
    loaded(strict, "triangle_and_polyline.obj", 1);
}

// ---------------------------------------------------------------------------------------------
// Numbers and coordinates

#[test]
fn bad_numbers_name_the_token_and_line() {
    assert_strict_error("bad_number_exponent.obj", 2, "bad number '1.0e'");
    assert_strict_error("bad_number_plus_e.obj", 3, "bad number '3.1+e2'");
    // Only the bad line is counted, not the face that uses its vertex.
    let e = strict("bad_number_plus_e.obj").unwrap_err().to_string();
    assert!(!e.contains("more bad line"), "{e}");
    // Lenient: the vertex is skipped, and with it the only face.
    assert_empty(
        lenient("bad_number_exponent.obj"),
        &bad("bad_number_exponent.obj"),
        "first problem: line 2: bad number '1.0e'",
    );
}

#[test]
fn nan_and_inf_coordinates() {
    let p = bad("nan_vertex.obj");
    assert_strict_error("nan_vertex.obj", 4, "non-finite number 'nan'");
    let s = loaded(lenient, "nan_vertex.obj", 2);
    assert_eq!(
        kinds(&warnings(&s)),
        [
            (WarningKind::NonFiniteNumber, p.clone(), Some(4)),
            (WarningKind::FaceUsesSkippedVertex, p.clone(), Some(7)),
        ]
    );
    assert!(s
        .mesh
        .positions
        .iter()
        .all(|p| p.iter().all(|x| x.is_finite())));
    assert_strict_error("inf_vertex.obj", 3, "non-finite number 'inf'");
    // 1e39 overflows f32 to infinity
    assert_strict_error("overflowing_coordinate.obj", 3, "non-finite number '1e39'");
}

#[test]
fn enormous_coordinates() {
    assert_strict_error(
        "enormous_coordinate.obj",
        4,
        "enormous coordinate '1e20' (|x| > 1e18",
    );
    let s = loaded(lenient, "enormous_coordinate.obj", 1);
    assert_eq!(warnings(&s).len(), 2);
}

#[test]
fn vertex_weight_zero() {
    assert_strict_error("zero_weight.obj", 3, "vertex weight w = 0");
}

#[test]
fn strict_error_lists_the_other_bad_lines_lenient_warns_per_kind() {
    let p = bad("several_problems.obj");
    assert_strict_error(
        "several_problems.obj",
        5,
        "bad number 'x' (and 3 more bad lines: 8, 10, 11; lenient loading skips them)",
    );
    let s = loaded(lenient, "several_problems.obj", 2);
    let at = |kind, line| (kind, p.clone(), Some(line));
    assert_eq!(
        kinds(&warnings(&s)),
        [
            at(WarningKind::BadNumber, 5),
            at(WarningKind::NonFiniteNumber, 8),
            at(WarningKind::FaceUsesSkippedVertex, 9),
            at(WarningKind::IndexZero, 10),
            at(WarningKind::IndexOutOfRange, 11),
        ]
    );
}

#[test]
fn degenerate_triangles_are_dropped_and_counted() {
    loads_with_one_warning(
        strict,
        "degenerate_triangles.obj",
        1,
        WarningKind::DegenerateTriangle,
        6,
        "(lines 6, 8)",
    );
}

#[test]
fn unsupported_obj_statements_warn_once_per_kind() {
    let s = loaded(strict, "unsupported_statements.obj", 1);
    let w = warnings(&s);
    let d = bad("unsupported_statements.obj");
    assert_eq!(
        kinds(&w),
        [
            (WarningKind::UnsupportedStatement, d.clone(), Some(4)),
            (WarningKind::UnsupportedStatement, d.clone(), Some(6)),
        ]
    );
    assert!(w[0].message.contains("'curv'") && w[0].message.contains("(lines 4, 5)"));
    assert!(w[1].message.contains("'vp'"));
}

// ---------------------------------------------------------------------------------------------
// Materials and lights

#[test]
fn missing_mtl_is_a_warning_and_faces_are_grey() {
    let s = loaded(strict, "missing_mtl.obj", 1);
    let w = warnings(&s);
    assert_eq!(
        kinds(&w),
        [
            (
                WarningKind::MissingMaterialLibrary,
                bad("does_not_exist.mtl"),
                None
            ),
            (
                WarningKind::UnknownMaterial,
                bad("missing_mtl.obj"),
                Some(5)
            ),
        ]
    );
    let mtllib_at = format!("mtllib at {}:1", bad("missing_mtl.obj").display());
    assert!(w[0].message.contains(&mtllib_at), "{}", w[0]);
    assert!(w[1].message.contains("'red'"), "{}", w[1]);
    let m = &s.materials[s.mesh.material_ids[0] as usize];
    assert_eq!(m.diffuse, Vec3::splat(0.5));
}

#[test]
fn unreadable_mtl_is_a_warning() {
    let dir = tmpdir("unreadable-mtl");
    let obj = dir.join("scene.obj");
    std::fs::write(&obj, "mtllib dir.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    std::fs::create_dir(dir.join("dir.mtl")).unwrap(); // reading a directory fails
    let s = load_path(&obj, false).unwrap();
    assert_eq!(s.mesh.triangle_count(), 1);
    assert_one_warning(
        &s,
        WarningKind::MissingMaterialLibrary,
        &dir.join("dir.mtl"),
        None,
        "",
    );
    // A UTF-16 MTL is unusable as a whole: warning, default grey.
    let obj2 = dir.join("scene2.obj");
    std::fs::write(
        &obj2,
        "mtllib wide.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    let wide: Vec<u8> = [0xFF, 0xFE]
        .into_iter()
        .chain(
            "newmtl a\nKd 1 0 0\n"
                .encode_utf16()
                .flat_map(u16::to_le_bytes),
        )
        .collect();
    std::fs::write(dir.join("wide.mtl"), wide).unwrap();
    let s = load_path(&obj2, false).unwrap();
    assert_one_warning(
        &s,
        WarningKind::MaterialLibraryNotText,
        &dir.join("wide.mtl"),
        None,
        "UTF-16 encoded",
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unknown_usemtl_is_a_warning_with_its_line() {
    let s = loads_with_one_warning(
        strict,
        "unknown_usemtl.obj",
        2,
        WarningKind::UnknownMaterial,
        8,
        "'blue'",
    );
    let kd = triangle_diffuse(&s);
    assert!(kd.contains(&Vec3::new(1.0, 0.0, 0.0)));
    assert!(kd.contains(&Vec3::splat(0.5)));
}

#[test]
fn mtl_typo_drops_only_that_line() {
    let s = strict("mtl_typo.obj").unwrap();
    let mtl = bad("mtl_typo.mtl");
    let w = warnings(&s);
    let at = |line| (WarningKind::BadMtlStatement, mtl.clone(), Some(line));
    assert_eq!(kinds(&w), [at(3), at(7), at(10)]);
    for (w, what) in w.iter().zip(["'Kd'", "'O.5'", "'Ni'"]) {
        assert!(w.message.contains(what), "{w}");
    }
    let by_name = |n: &str| s.materials.iter().find(|m| m.name == n).unwrap();
    let a = by_name("a");
    assert_eq!(a.diffuse, Vec3::splat(0.5), "Kd fell back to the default");
    assert_eq!(a.specular, Vec3::splat(0.25), "Ks after the typo is kept");
    assert_eq!(a.shininess, 50.0);
    let b = by_name("b");
    assert_eq!(
        b.emission,
        Vec3::new(1.0, 2.0, 3.0),
        "Ke after the typo is kept"
    );
    // b emits: no "no light" warning
    assert!(!s.warnings.iter().any(|w| w.kind == WarningKind::NoLight));
}

#[test]
fn unsupported_mtl_statements_warn_once_per_kind() {
    let s = strict("mtl_unsupported.obj").unwrap();
    let mtl = bad("mtl_unsupported.mtl");
    let w = warnings(&s);
    let at = |kind, line| (kind, mtl.clone(), Some(line));
    assert_eq!(
        kinds(&w),
        [
            at(WarningKind::UnsupportedStatement, 7),
            at(WarningKind::UnsupportedOption, 9),
            at(WarningKind::UnsupportedStatement, 12),
            at(WarningKind::MissingTexture, 5),
            at(WarningKind::MissingTexture, 6),
            at(WarningKind::MissingTexture, 11),
        ],
        "{w:#?}"
    );
    for (w, what) in w.iter().zip(["'Ps'", "'d -halo'", "'Kd spectral'"]) {
        assert!(w.message.contains(what), "{w}");
    }
    // Texture maps are read now: the files do not exist (the second map_Kd replaces the
    // first, whose file is never looked at).
    let missing = |w: &Warning, line: usize, file: &str, kw: &str, mat: &str, fallback: &str| {
        assert_eq!(w.line, Some(line), "{w}");
        let m = &w.message;
        assert!(
            m.contains(&format!("'{}' (No such file", bad(file).display())),
            "{w}"
        );
        assert!(
            m.contains(&format!(
                "for {kw} of material '{mat}'; the material {fallback}"
            )),
            "{w}"
        );
    };
    missing(w[3], 5, "b.png", "map_Kd", "a", "keeps its Kd");
    missing(
        w[4],
        6,
        "n.png",
        "bump",
        "a",
        "keeps its unperturbed shading normals",
    );
    missing(w[5], 11, "c.png", "map_Kd", "b", "keeps its Kd");
    let a = s.materials.iter().find(|m| m.name == "a").unwrap();
    assert_eq!(a.diffuse, Vec3::splat(0.6));
    assert!(a.textures.is_empty());
    assert_eq!(a.emission, Vec3::ONE);
    assert_eq!(
        a.kind,
        clustray::scene::MaterialKind::Dielectric,
        "d 0.9 kept"
    );
}

#[test]
fn two_mtllibs_on_one_line_and_tab_separated_usemtl() {
    let s = strict("two_mtllibs.obj").unwrap();
    assert!(warnings(&s).is_empty(), "{:?}", s.warnings);
    let kd = triangle_diffuse(&s);
    assert_eq!(kd, vec![Vec3::X, Vec3::Z]);
}

#[test]
fn zero_area_emitter_is_dropped_and_scene_has_no_light() {
    let s = loaded(strict, "zero_area_emitter.obj", 1);
    assert!(s.emissive_triangles().is_empty());
    let d = bad("zero_area_emitter.obj");
    let w: Vec<&Warning> = s.warnings.iter().collect();
    assert_eq!(
        kinds(&w),
        [
            (WarningKind::DegenerateTriangle, d.clone(), Some(9)),
            (WarningKind::DegenerateEmitter, d.clone(), None),
            (WarningKind::NoLight, d.clone(), None),
        ]
    );
    assert!(w[1].message.starts_with("1 emissive triangle "), "{}", w[1]);
}

#[test]
fn negative_emission_is_clamped_with_a_warning() {
    let s = strict("negative_emitter.obj").unwrap();
    assert_eq!(
        s.materials[s.mesh.material_ids[0] as usize].emission,
        Vec3::ZERO
    );
    let w: Vec<&Warning> = s.warnings.iter().collect();
    assert_eq!(
        kinds(&w),
        [
            (
                WarningKind::NegativeEmission,
                bad("negative_emitter.mtl"),
                Some(3)
            ),
            (WarningKind::NoLight, bad("negative_emitter.obj"), None),
        ]
    );
    assert!(w[0].message.contains("'Ke -1 -2 -3'") && w[0].message.contains("'neg'"));
}

#[test]
fn no_light_is_a_warning_and_emissive_triangles_is_empty() {
    let s = strict("no_light.obj").unwrap();
    assert!(s.emissive_triangles().is_empty());
    let w: Vec<&Warning> = s.warnings.iter().collect();
    assert_eq!(
        kinds(&w),
        [(WarningKind::NoLight, bad("no_light.obj"), None)]
    );
}

/// The printed text of warnings (what `clustray: warning: ...` lines show) is an interface:
/// `FILE:LINE: MESSAGE`, or `FILE: MESSAGE`, exactly as it was when warnings were strings.
#[test]
fn warning_text_is_file_line_and_message() {
    let s = strict("no_light.obj").unwrap();
    assert_eq!(
        s.warnings[0].to_string(),
        format!(
            "{}: no light: no emissive triangle (non-zero emission and area) and a black sky \
             (no environment, envmap or sun); the image will be black",
            bad("no_light.obj").display()
        )
    );
    let s = strict("short_faces.obj").unwrap();
    assert_eq!(
        warnings(&s)[0].to_string(),
        format!(
            "{}:4: face with fewer than 3 vertices ignored: 2 lines (lines 4, 5); first: face \
             has 2 vertices",
            bad("short_faces.obj").display()
        )
    );
    let s = strict("missing_mtl.obj").unwrap();
    assert_eq!(
        warnings(&s)[1].to_string(),
        format!(
            "{}:5: usemtl 'red': no such material in the material libraries; its faces are \
             default grey",
            bad("missing_mtl.obj").display()
        )
    );
}

// ---------------------------------------------------------------------------------------------
// Sidecar

#[test]
fn sidecar_errors_name_file_and_line() {
    let cases = [
        (
            "sidecar_syntax.obj",
            "sidecar_syntax.toml",
            4,
            "invalid array",
        ),
        (
            "sidecar_bad_fov.obj",
            "sidecar_bad_fov.toml",
            4,
            "camera.fov = 190 must lie in (0, 180)",
        ),
        (
            "sidecar_unknown_key.obj",
            "sidecar_unknown_key.toml",
            2,
            "unknown field `hieght`",
        ),
    ];
    for (obj, toml, line, needle) in cases {
        match strict(obj) {
            Err(e @ SceneError::Sidecar(SidecarError::Parse(_))) => {
                assert_eq!(e.line(), Some(line), "{e}");
                let m = e.to_string();
                assert!(
                    m.starts_with(&format!("{}:{line}: ", bad(toml).display())),
                    "{m}"
                );
                assert!(m.contains(needle), "{m}");
            }
            r => panic!("{obj}: expected a sidecar error, got {r:?}"),
        }
        // ignore_sidecar skips it
        let s = load_obj(
            &bad(obj),
            &LoadOptions {
                ignore_sidecar: true,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(s.mesh.triangle_count(), 1);
    }
}

// ---------------------------------------------------------------------------------------------
// Size

fn write_grid(path: &Path, n: usize) -> usize {
    use std::io::Write;
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    for j in 0..=n {
        for i in 0..=n {
            writeln!(f, "v {i} {j} 0").unwrap();
        }
    }
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i + 1;
            writeln!(f, "f {} {} {} {}", a, a + 1, a + n + 2, a + n + 1).unwrap();
        }
    }
    f.flush().unwrap();
    2 * n * n
}

#[test]
fn too_many_triangles_fail_clearly_before_allocating() {
    let dir = tmpdir("limit");
    let p = dir.join("grid.obj");
    let tris = write_grid(&p, 10); // 200 triangles, faces on lines 122..221
    let opts = |max| LoadOptions {
        max_triangles: Some(max),
        ..Default::default()
    };
    assert_eq!(
        load_obj(&p, &opts(200)).unwrap().mesh.triangle_count(),
        tris
    );
    match load_obj(&p, &opts(99)) {
        Err(e @ SceneError::TooLarge { .. }) => {
            // face 50 (line 121 + 50) brings the count to 100
            assert_eq!(e.line(), Some(171), "{e}");
            let m = e.to_string();
            assert!(
                m.starts_with(&format!(
                    "{}:171: scene too large: more than 99 triangles",
                    p.display()
                )),
                "{m}"
            );
        }
        r => panic!("expected TooLarge, got {r:?}"),
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_million_triangles_load() {
    let dir = tmpdir("million");
    let p = dir.join("grid.obj");
    let tris = write_grid(&p, 708); // 1,002,528 triangles
    let t = std::time::Instant::now();
    let s = load_obj(&p, &LoadOptions::default()).unwrap();
    assert_eq!(s.mesh.triangle_count(), tris);
    assert_eq!(s.mesh.positions.len(), 709 * 709);
    eprintln!("loaded {tris} triangles in {:?}", t.elapsed());
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------------------------------------------------
// Never panic

#[test]
fn random_mutations_of_a_valid_file_never_panic() {
    let dir = tmpdir("mutate");
    let base = std::fs::read(bad("syntax_variants.obj")).unwrap();
    let mtl = b"newmtl m\nKd 0.5 0.5 0.5\nKe 1 1 1\nNs 10\nillum 2\n";
    let alphabet = b" \n\t/-+.#0123456789eEnaifvtnlp\\\x00\xff\xe9";
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut rnd = |n: usize| {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x % n as u64) as usize
    };
    let obj = dir.join("m.obj");
    for round in 0..400 {
        let mut bytes = b"mtllib m.mtl\nusemtl m\n".to_vec();
        bytes.extend_from_slice(&base);
        let mut m = mtl.to_vec();
        for _ in 0..1 + rnd(6) {
            let target = if rnd(4) == 0 { &mut m } else { &mut bytes };
            let pos = rnd(target.len() + 1);
            match rnd(3) {
                0 if pos < target.len() => {
                    target.remove(pos);
                }
                1 if pos < target.len() => target[pos] = alphabet[rnd(alphabet.len())],
                _ => target.insert(pos, alphabet[rnd(alphabet.len())]),
            }
        }
        std::fs::write(&obj, &bytes).unwrap();
        std::fs::write(dir.join("m.mtl"), &m).unwrap();
        for len in [false, true] {
            let r = std::panic::catch_unwind(|| load_path(&obj, len));
            let r = r.unwrap_or_else(|_| {
                panic!(
                    "round {round}: loader panicked on:\n{}\n--- mtl:\n{}",
                    String::from_utf8_lossy(&bytes),
                    String::from_utf8_lossy(&m)
                )
            });
            if let Err(e) = r {
                assert!(e.to_string().starts_with(&obj.display().to_string()), "{e}");
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bundled_cornell_box_loads_strictly_without_warnings() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box.obj");
    let s = load_obj(&p, &LoadOptions::default()).unwrap();
    assert!(s.warnings.is_empty(), "{:#?}", s.warnings);
    assert!(!s.emissive_triangles().is_empty());
    assert!(s.mesh.triangle_count() >= 30);
}

#[test]
fn mtllib_pointing_at_a_device_is_a_warning_not_a_hang() {
    // Found while fuzzing: `mtllib /dev/zero` used to read until memory ran out.
    let dir = std::env::temp_dir().join(format!("clustray-devzero-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let obj = dir.join("a.obj");
    std::fs::write(
        &obj,
        "mtllib /dev/zero\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    let scene = clustray::scene::load_obj(&obj, &clustray::scene::LoadOptions::default()).unwrap();
    assert_eq!(scene.mesh.triangle_count(), 1);
    assert!(
        scene.warnings.iter().any(|w| {
            w.kind == WarningKind::MissingMaterialLibrary
                && w.file == Path::new("/dev/zero")
                && w.message.contains("not a regular file")
        }),
        "{:?}",
        scene.warnings
    );
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------------------------
// Texture coordinates and textures

fn textured(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/textured")
        .join(name)
}

#[test]
fn textured_scene_loads_uvs_and_every_map() {
    use clustray::scene::texture::{Channel, ColorSpace};
    use glam::{Vec2, Vec4};
    let s = load_obj(&textured("textured.obj"), &LoadOptions::default()).unwrap();
    assert!(s.warnings.is_empty(), "{:#?}", s.warnings);
    assert_eq!(s.mesh.triangle_count(), 4);
    // The quad's corners carry their uvs; the light has none (its vertices get 0, 0).
    let uvs = s.mesh.uvs.as_ref().expect("uvs");
    assert_eq!(uvs.len(), s.mesh.positions.len());
    for t in 0..s.mesh.triangle_count() {
        let m = &s.materials[s.mesh.material_ids[t] as usize];
        let [a, b, c] = s.mesh.triangle(t);
        let uv = s.mesh.uv(t, 0.25, 0.5).unwrap();
        if m.name == "checker" {
            // On this quad uv = (x, y).
            let p = a * 0.25 + b * 0.25 + c * 0.5;
            assert!((uv - Vec2::new(p.x, p.y)).length() < 1e-6, "{uv} at {p}");
            assert!(s
                .mesh
                .shading_normal(t, 0.2, 0.2)
                .unwrap()
                .abs_diff_eq(Vec3::Z, 1e-6));
        } else {
            assert_eq!(uv, Vec2::ZERO);
        }
    }
    let m = s.materials.iter().find(|m| m.name == "checker").unwrap();
    assert_eq!(
        m.diffuse,
        Vec3::splat(0.8),
        "Kd kept for when the texture is missing"
    );
    let kd = m.textures.diffuse.as_ref().expect("map_Kd");
    let ks = m.textures.specular.as_ref().expect("map_Ks");
    assert!(
        std::sync::Arc::ptr_eq(&kd.texture, &ks.texture),
        "one decode per file"
    );
    assert_eq!(kd.color_space, ColorSpace::Srgb);
    assert_eq!(kd.options.scale, Vec2::splat(2.0));
    let tex = &kd.texture;
    assert_eq!((tex.width(), tex.height()), (4, 4));
    // Known texels: top-left red, bottom-right blue, (1, 0) white.
    assert_eq!(
        tex.texel(0, 0, ColorSpace::Srgb),
        Vec4::new(1.0, 0.0, 0.0, 1.0)
    );
    assert_eq!(
        tex.texel(3, 3, ColorSpace::Srgb),
        Vec4::new(0.0, 0.0, 1.0, 1.0)
    );
    assert_eq!(tex.texel(1, 0, ColorSpace::Srgb), Vec4::ONE);
    // v = 0 is the bottom of the image: the bottom-right texel's centre is at (7/8, 1/8) in
    // texture coordinates, (7/16, 1/16) on the mesh with -s 2 2.
    assert_eq!(
        kd.sample(Vec2::new(7.0 / 16.0, 1.0 / 16.0)),
        Vec4::new(0.0, 0.0, 1.0, 1.0)
    );
    assert_eq!(
        kd.sample(Vec2::new(1.0 / 16.0, 7.0 / 16.0)),
        Vec4::new(1.0, 0.0, 0.0, 1.0)
    );
    // map_d: the image has alpha (top row opaque, bottom transparent): halfway is 0.5.
    let d = m.textures.alpha.as_ref().expect("map_d");
    assert_eq!(d.channel, Channel::Alpha);
    assert_eq!(d.scalar(Vec2::new(0.25, 0.75)), 1.0);
    assert_eq!(d.scalar(Vec2::new(0.25, 0.25)), 0.0);
    assert_eq!(d.scalar(Vec2::new(0.25, 0.5)), 0.5);
    // bump -bm 0.5 over a ramp rising 25/255 per texel (8 texels): gradient 0.5 * 25 * 8 / 255.
    let b = m.textures.bump.as_ref().expect("bump");
    assert_eq!(b.options.bump_multiplier, 0.5);
    let g = b.bump(Vec2::new(0.5, 0.5)).gradient;
    assert!(
        (g.x - 0.5 * 25.0 * 8.0 / 255.0).abs() < 1e-4 && g.y.abs() < 1e-6,
        "{g}"
    );
    let n = m
        .textures
        .normal
        .as_ref()
        .expect("norm")
        .normal(Vec2::splat(0.3));
    assert!(n.abs_diff_eq(Vec3::Z, 0.01), "{n}");
    let light = s.materials.iter().find(|m| m.name == "light").unwrap();
    assert!(light.textures.is_empty());
    assert!(!s.emissive_triangles().is_empty());
}

fn write_scene(dir: &Path, obj: &str, mtl: &str) -> PathBuf {
    std::fs::write(dir.join("s.mtl"), mtl).unwrap();
    let p = dir.join("s.obj");
    std::fs::write(&p, format!("mtllib s.mtl\n{obj}")).unwrap();
    p
}

/// The scene in `dir` of [`QUAD`] as two triangles, of materials `a` and `b` of the MTL `mtl`,
/// loaded strictly.
fn two_quads(dir: &Path, mtl: &str) -> Scene {
    let obj = format!("{QUAD}usemtl a\nf 1/1 2/2 3/3\nusemtl b\nf 1/1 3/3 4/4\n");
    load_path(&write_scene(dir, &obj, mtl), false).unwrap()
}

const QUAD: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n";

#[test]
fn a_missing_texture_is_one_warning_naming_material_and_file() {
    let dir = tmpdir("missing-texture");
    let s = two_quads(
        &dir,
        "newmtl a\nKd 0.3 0.2 0.1\nmap_Kd no such.png\nnewmtl b\nmap_Kd no such.png\n",
    );
    let missing = dir.join("no such.png");
    assert_one_warning(
        &s,
        WarningKind::MissingTexture,
        &dir.join("s.mtl"),
        Some(3),
        &format!("'{}'", missing.display()),
    );
    assert!(warnings(&s)[0].message.contains(
        "for map_Kd of material 'a' (and 1 more use of it, whose materials fall back the same way)"
    ));
    let a = s.materials.iter().find(|m| m.name == "a").unwrap();
    assert_eq!(a.diffuse, Vec3::new(0.3, 0.2, 0.1));
    assert!(a.textures.is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn jpeg_tga_hdr_and_exr_textures_decode() {
    use clustray::scene::texture::ColorSpace;
    let dir = tmpdir("formats");
    let rgb = |w: u32, h: u32, f: &dyn Fn(u32, u32) -> [u8; 3]| {
        image::RgbImage::from_fn(w, h, |x, y| image::Rgb(f(x, y)))
    };
    // JPEG is lossy: a flat colour survives to within a few levels.
    rgb(8, 8, &|_, _| [200, 100, 50])
        .save(dir.join("flat.jpg"))
        .unwrap();
    // TGA is exact.
    rgb(2, 1, &|x, _| {
        if x == 0 {
            [10, 20, 30]
        } else {
            [40, 50, 60]
        }
    })
    .save(dir.join("two.tga"))
    .unwrap();
    image::Rgb32FImage::from_pixel(1, 1, image::Rgb([2.5, 0.5, 0.125]))
        .save(dir.join("sky.hdr"))
        .unwrap();
    // OpenEXR through the crate's bindings: RGB + A, linear floats, exact.
    let (exr_rgb, exr_a) = ([[4.0f32, 0.25, 0.5], [0.0, 1.0, 8.0]], [0.0f32, 1.0]);
    clustray::image_io::write_exr(
        &dir.join("cut.exr"),
        2,
        1,
        &[
            clustray::image_io::ExrLayer::rgb("", &exr_rgb),
            clustray::image_io::ExrLayer {
                name: "",
                channels: clustray::image_io::ExrChannels::Single("A", &exr_a),
            },
        ],
    )
    .unwrap();
    // A truncated one is refused with the library's reason.
    std::fs::write(dir.join("broken.exr"), [0x76, 0x2F, 0x31, 0x01, 0, 0]).unwrap();
    let s = two_quads(&dir, "newmtl a\nmap_Kd flat.jpg\nmap_Ks two.tga\nnewmtl b\nmap_Kd sky.hdr\nmap_d cut.exr\nmap_Ks broken.exr\n");
    assert_one_warning(
        &s,
        WarningKind::MissingTexture,
        &dir.join("s.mtl"),
        Some(7),
        "(OpenEXR: ",
    );
    let by = |n: &str| s.materials.iter().find(|m| m.name == n).unwrap();
    let jpg = by("a").textures.diffuse.as_ref().unwrap();
    let c = jpg.texture.texel(3, 3, ColorSpace::Linear) * 255.0;
    assert!((c.x - 200.0).abs() < 4.0 && (c.y - 100.0).abs() < 4.0 && (c.z - 50.0).abs() < 4.0);
    let tga = &by("a").textures.specular.as_ref().unwrap().texture;
    assert_eq!(
        tga.texel(1, 0, ColorSpace::Linear).truncate() * 255.0,
        Vec3::new(40.0, 50.0, 60.0)
    );
    let hdr = by("b").textures.diffuse.as_ref().unwrap();
    assert!(hdr.texture.is_float());
    assert_eq!(hdr.color_space, ColorSpace::Linear, "HDR is linear already");
    let v = hdr.sample(glam::Vec2::splat(0.5));
    assert!(
        (v.x - 2.5).abs() < 0.02 && (v.z - 0.125).abs() < 0.002,
        "{v}"
    );
    let exr = &by("b").textures.alpha.as_ref().unwrap().texture;
    assert!(exr.is_float() && exr.has_alpha());
    assert_eq!(
        [0, 1].map(|x| exr.texel(x, 0, ColorSpace::Linear)),
        [
            glam::Vec4::new(4.0, 0.25, 0.5, 0.0),
            glam::Vec4::new(0.0, 1.0, 8.0, 1.0)
        ]
    );
    assert!(
        by("b").textures.specular.is_none(),
        "the broken map is not used"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn uv_and_normal_indices_make_distinct_vertices() {
    let dir = tmpdir("uv-vertices");
    // A shared edge whose vertices have different uvs on the two faces (a seam), one-value
    // and three-value vt, relative indices, and a face without uvs.
    let obj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0.5\nvt 0.25 0.75 0\nvt 1 1\nvn 0 0 1\n\
               f 1/1/1 2/2/1 3/3/1\nf -4/-1/-1 -2/-2/-1 -1/-3/-1\nf 1 3 4\n";
    std::fs::write(dir.join("s.obj"), obj).unwrap();
    let s = load_path(&dir.join("s.obj"), false).unwrap();
    let m = &s.mesh;
    assert_eq!(m.triangle_count(), 3);
    let uvs = m.uvs.as_ref().unwrap();
    let corner_uv = |t: usize, k: usize| uvs[m.indices[t][k] as usize];
    assert_eq!(corner_uv(0, 0), [0.5, 0.0], "one-value vt: v = 0");
    assert_eq!(corner_uv(0, 1), [0.25, 0.75]);
    assert_eq!(corner_uv(1, 0), [1.0, 1.0], "-1 is the last vt");
    assert_eq!(corner_uv(1, 2), [0.5, 0.0]);
    assert_eq!(corner_uv(2, 1), [0.0, 0.0], "no vt: (0, 0)");
    // (uv, normal) combinations: vertex 1 has three, vertex 2 one, vertex 3 three, vertex 4 two.
    assert_eq!(m.positions.len(), 3 + 1 + 3 + 2);
    let normals = m.normals.as_ref().unwrap();
    assert_eq!(
        normals[m.indices[2][0] as usize], [0.0; 3],
        "no vn: zero normal"
    );
    assert_eq!(normals[m.indices[0][0] as usize], [0.0, 0.0, 1.0]);
    assert!(warnings(&s).is_empty(), "{:?}", s.warnings);
    std::fs::remove_dir_all(&dir).unwrap();
}
