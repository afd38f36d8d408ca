//! Hostile scene input: every case of the corpus in `tests/data/bad/` (and a few generated
//! ones that must be binary or UTF-16) with its exact outcome, strict and lenient.

use clustray::scene::{load_obj, LoadOptions, Scene, SceneError, SidecarError};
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
        Err(e @ SceneError::Parse { .. }) => {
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
fn warnings(s: &Scene) -> Vec<&str> {
    s.warnings
        .iter()
        .map(String::as_str)
        .filter(|w| !w.contains(": no light:"))
        .collect()
}

#[track_caller]
fn assert_one_warning(s: &Scene, starts: &str, needle: &str) {
    let w = warnings(s);
    assert_eq!(w.len(), 1, "{w:#?}");
    assert!(
        w[0].starts_with(starts),
        "'{}' should start with '{starts}'",
        w[0]
    );
    assert!(
        w[0].contains(needle),
        "'{}' should contain '{needle}'",
        w[0]
    );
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
        assert_empty(f("empty.obj"), &bad("empty.obj"), "no faces");
        assert_empty(
            f("comments_only.obj"),
            &bad("comments_only.obj"),
            "no faces",
        );
        assert_empty(
            f("vertices_only.obj"),
            &bad("vertices_only.obj"),
            "no faces",
        );
    }
}

#[test]
fn truncated_last_line_is_reported() {
    let p = bad("truncated.obj");
    assert_parse_error(strict("truncated.obj"), &p, 5, "may be truncated");
    let s = lenient("truncated.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 1);
    assert_one_warning(
        &s,
        &format!("{}:5: bad vertex: 1 line", p.display()),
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
    assert_one_warning(&s, &format!("{}:4: binary data: 1 line", q.display()), "");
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
    let s = strict("latin1.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 1);
    assert_one_warning(
        &s,
        &format!(
            "{}:1: 2 lines are not valid UTF-8",
            bad("latin1.obj").display()
        ),
        "Latin-1",
    );
}

#[test]
fn line_endings_bom_comments_and_syntax_variants() {
    for name in ["crlf.obj", "cr_only.obj", "utf8_bom.obj"] {
        let s = strict(name).unwrap();
        assert_eq!(s.mesh.triangle_count(), 1, "{name}");
        assert!(warnings(&s).is_empty(), "{name}: {:?}", s.warnings);
    }
    // trailing comments, w, vertex colours, one-value vt, v/vt/vn, line continuation
    let s = strict("syntax_variants.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 2);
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
    let p = bad("index_out_of_range.obj");
    assert_parse_error(
        strict("index_out_of_range.obj"),
        &p,
        6,
        "vertex index 9 out of range (4 defined before this line)",
    );
    let s = lenient("index_out_of_range.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 2);
    assert_one_warning(
        &s,
        &format!("{}:6: index out of range: 1 line", p.display()),
        "skipped",
    );
}

#[test]
fn zero_index_strict_error_lenient_drops_the_face() {
    let p = bad("index_zero.obj");
    assert_parse_error(
        strict("index_zero.obj"),
        &p,
        4,
        "vertex index 0 (OBJ indices start at 1)",
    );
    let s = lenient("index_zero.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 1);
    assert_one_warning(&s, &format!("{}:4: index 0: 1 line", p.display()), "");
}

#[test]
fn negative_relative_indices_work() {
    let s = strict("negative_indices.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 2);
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
    assert_parse_error(
        strict("negative_index_out_of_range.obj"),
        &bad("negative_index_out_of_range.obj"),
        4,
        "vertex index -9 out of range (3 defined before this line)",
    );
    assert_parse_error(
        strict("texcoord_index_out_of_range.obj"),
        &bad("texcoord_index_out_of_range.obj"),
        5,
        "texture coordinate index -99 out of range in '1/-99'",
    );
    assert_parse_error(
        strict("normal_index_huge.obj"),
        &bad("normal_index_huge.obj"),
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
    assert_parse_error(
        strict("bad_face_token.obj"),
        &bad("bad_face_token.obj"),
        4,
        "bad face vertex '1/1/1/1'",
    );
}

#[test]
fn faces_with_fewer_than_three_vertices_are_ignored_with_a_warning() {
    let s = strict("short_faces.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 1);
    assert_one_warning(
        &s,
        &format!(
            "{}:4: face with fewer than 3 vertices ignored: 2 lines (lines 4, 5)",
            bad("short_faces.obj").display()
        ),
        "",
    );
}

// ---------------------------------------------------------------------------------------------
// Polygons

#[test]
fn convex_quad_gives_two_triangles() {
    let s = strict("quad.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 2);
    assert_eq!(total_area(&s), 2.0);
    for t in 0..2 {
        assert!(normal(&s, t).abs_diff_eq(Vec3::Z, 1e-6));
    }
}

#[test]
fn concave_polygons_are_ear_clipped_not_fanned() {
    // Dart of area 6: a fan from the first vertex would give areas 2 + 8 with one triangle
    // flipped; the correct triangulation has area 6 and both normals +z.
    let s = strict("concave_quad.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 2);
    assert_eq!(total_area(&s), 6.0);
    for t in 0..2 {
        assert!(normal(&s, t).abs_diff_eq(Vec3::Z, 1e-6), "triangle {t}");
    }
    // L-shaped hexagon of area 3 whose first vertex is the reflex one.
    let s = strict("concave_hexagon.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 4);
    assert_eq!(total_area(&s), 3.0);
    for t in 0..4 {
        assert!(normal(&s, t).abs_diff_eq(Vec3::Z, 1e-6), "triangle {t}");
    }
    assert!(warnings(&s).is_empty());
}

#[test]
fn self_intersecting_polygon_is_fanned_with_a_warning() {
    let s = strict("self_intersecting.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 2);
    assert_one_warning(
        &s,
        &format!(
            "{}:6: polygon triangulated as a fan: 1 line",
            bad("self_intersecting.obj").display()
        ),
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
    let s = strict("triangle_and_polyline.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 1);
}

// ---------------------------------------------------------------------------------------------
// Numbers and coordinates

#[test]
fn bad_numbers_name_the_token_and_line() {
    assert_parse_error(
        strict("bad_number_exponent.obj"),
        &bad("bad_number_exponent.obj"),
        2,
        "bad number '1.0e'",
    );
    assert_parse_error(
        strict("bad_number_plus_e.obj"),
        &bad("bad_number_plus_e.obj"),
        3,
        "bad number '3.1+e2'",
    );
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
    assert_parse_error(strict("nan_vertex.obj"), &p, 4, "non-finite number 'nan'");
    let s = lenient("nan_vertex.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 2);
    let w = warnings(&s);
    assert_eq!(w.len(), 2, "{w:#?}");
    assert!(w[0].starts_with(&format!("{}:4: non-finite number: 1 line", p.display())));
    assert!(w[1].starts_with(&format!(
        "{}:7: face using a skipped vertex: 1 line",
        p.display()
    )));
    assert!(s
        .mesh
        .positions
        .iter()
        .all(|p| p.iter().all(|x| x.is_finite())));
    assert_parse_error(
        strict("inf_vertex.obj"),
        &bad("inf_vertex.obj"),
        3,
        "non-finite number 'inf'",
    );
    // 1e39 overflows f32 to infinity
    assert_parse_error(
        strict("overflowing_coordinate.obj"),
        &bad("overflowing_coordinate.obj"),
        3,
        "non-finite number '1e39'",
    );
}

#[test]
fn enormous_coordinates() {
    let p = bad("enormous_coordinate.obj");
    assert_parse_error(
        strict("enormous_coordinate.obj"),
        &p,
        4,
        "enormous coordinate '1e20' (|x| > 1e18",
    );
    let s = lenient("enormous_coordinate.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 1);
    assert_eq!(warnings(&s).len(), 2);
}

#[test]
fn vertex_weight_zero() {
    assert_parse_error(
        strict("zero_weight.obj"),
        &bad("zero_weight.obj"),
        3,
        "vertex weight w = 0",
    );
}

#[test]
fn strict_error_lists_the_other_bad_lines_lenient_warns_per_kind() {
    let p = bad("several_problems.obj");
    assert_parse_error(
        strict("several_problems.obj"),
        &p,
        5,
        "bad number 'x' (and 3 more bad lines: 8, 10, 11; lenient loading skips them)",
    );
    let s = lenient("several_problems.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 2);
    let w = warnings(&s);
    let d = p.display();
    assert_eq!(w.len(), 5, "{w:#?}");
    assert!(w[0].starts_with(&format!("{d}:5: bad number: 1 line")));
    assert!(w[1].starts_with(&format!("{d}:8: non-finite number: 1 line")));
    assert!(w[2].starts_with(&format!("{d}:9: face using a skipped vertex: 1 line")));
    assert!(w[3].starts_with(&format!("{d}:10: index 0: 1 line")));
    assert!(w[4].starts_with(&format!("{d}:11: index out of range: 1 line")));
}

#[test]
fn degenerate_triangles_are_dropped_and_counted() {
    let s = strict("degenerate_triangles.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 1);
    assert_one_warning(
        &s,
        &format!(
            "{}:6: degenerate (zero-area) triangle dropped: 2 lines (lines 6, 8)",
            bad("degenerate_triangles.obj").display()
        ),
        "",
    );
}

#[test]
fn unsupported_obj_statements_warn_once_per_kind() {
    let s = strict("unsupported_statements.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 1);
    let w = warnings(&s);
    let d = bad("unsupported_statements.obj");
    assert_eq!(w.len(), 2, "{w:#?}");
    assert!(w[0].starts_with(&format!(
        "{}:4: unsupported statement 'curv' ignored: 2 lines (lines 4, 5)",
        d.display()
    )));
    assert!(w[1].starts_with(&format!(
        "{}:6: unsupported statement 'vp' ignored: 1 line",
        d.display()
    )));
}

// ---------------------------------------------------------------------------------------------
// Materials and lights

#[test]
fn missing_mtl_is_a_warning_and_faces_are_grey() {
    let s = strict("missing_mtl.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 1);
    let w = warnings(&s);
    assert_eq!(w.len(), 2, "{w:#?}");
    assert!(w[0].starts_with(&format!(
        "{}: cannot read material library",
        bad("does_not_exist.mtl").display()
    )));
    assert!(w[0].contains(&format!("mtllib at {}:1", bad("missing_mtl.obj").display())));
    assert!(w[1].starts_with(&format!(
        "{}:5: usemtl 'red': no such material",
        bad("missing_mtl.obj").display()
    )));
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
        &format!(
            "{}: cannot read material library",
            dir.join("dir.mtl").display()
        ),
        "default grey",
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
        &format!("{}: UTF-16 encoded", dir.join("wide.mtl").display()),
        "material library ignored",
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unknown_usemtl_is_a_warning_with_its_line() {
    let s = strict("unknown_usemtl.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 2);
    assert_one_warning(
        &s,
        &format!("{}:8: usemtl 'blue'", bad("unknown_usemtl.obj").display()),
        "default grey",
    );
    let kd: Vec<Vec3> = s
        .mesh
        .material_ids
        .iter()
        .map(|&m| s.materials[m as usize].diffuse)
        .collect();
    assert!(kd.contains(&Vec3::new(1.0, 0.0, 0.0)));
    assert!(kd.contains(&Vec3::splat(0.5)));
}

#[test]
fn mtl_typo_drops_only_that_line() {
    let s = strict("mtl_typo.obj").unwrap();
    let mtl = bad("mtl_typo.mtl");
    let w = warnings(&s);
    assert_eq!(w.len(), 3, "{w:#?}");
    assert!(w[0].starts_with(&format!(
        "{}:3: 'Kd' needs 1 or 3 numbers, found 2",
        mtl.display()
    )));
    assert!(w[1].starts_with(&format!("{}:7: bad number 'O.5'", mtl.display())));
    assert!(w[2].starts_with(&format!(
        "{}:10: 'Ni' needs 1 number, found 0",
        mtl.display()
    )));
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
    assert!(!s.warnings.iter().any(|w| w.contains("no light")));
}

#[test]
fn unsupported_mtl_statements_warn_once_per_kind() {
    let s = strict("mtl_unsupported.obj").unwrap();
    let mtl = bad("mtl_unsupported.mtl");
    let w = warnings(&s);
    let d = mtl.display();
    assert_eq!(w.len(), 5, "{w:#?}");
    assert!(w[0].starts_with(&format!(
        "{d}:4: unsupported statement 'map_Kd' ignored: 3 lines (lines 4, 5, 11)"
    )));
    assert!(w[1].starts_with(&format!(
        "{d}:6: unsupported statement 'bump' ignored: 1 line"
    )));
    assert!(w[2].starts_with(&format!("{d}:7: unsupported statement 'Pr' ignored")));
    assert!(w[3].starts_with(&format!("{d}:9: unsupported option 'd -halo' ignored")));
    assert!(w[4].starts_with(&format!(
        "{d}:12: unsupported statement 'Kd spectral' ignored"
    )));
    let a = s.materials.iter().find(|m| m.name == "a").unwrap();
    assert_eq!(a.diffuse, Vec3::splat(0.6));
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
    let kd: Vec<Vec3> = s
        .mesh
        .material_ids
        .iter()
        .map(|&m| s.materials[m as usize].diffuse)
        .collect();
    assert_eq!(kd, vec![Vec3::X, Vec3::Z]);
}

#[test]
fn zero_area_emitter_is_dropped_and_scene_has_no_light() {
    let s = strict("zero_area_emitter.obj").unwrap();
    assert_eq!(s.mesh.triangle_count(), 1);
    assert!(s.emissive_triangles().is_empty());
    let d = bad("zero_area_emitter.obj");
    let w = &s.warnings;
    assert_eq!(w.len(), 3, "{w:#?}");
    assert!(w[0].starts_with(&format!(
        "{}:9: degenerate (zero-area) triangle dropped: 1 line",
        d.display()
    )));
    assert!(w[1].starts_with(&format!(
        "{}: 1 emissive triangle of zero area dropped",
        d.display()
    )));
    assert!(w[2].starts_with(&format!("{}: no light:", d.display())));
}

#[test]
fn negative_emission_is_clamped_with_a_warning() {
    let s = strict("negative_emitter.obj").unwrap();
    assert_eq!(
        s.materials[s.mesh.material_ids[0] as usize].emission,
        Vec3::ZERO
    );
    let w = &s.warnings;
    assert_eq!(w.len(), 2, "{w:#?}");
    assert!(w[0].starts_with(&format!(
        "{}:3: negative emission 'Ke -1 -2 -3' in material 'neg' clamped to 0",
        bad("negative_emitter.mtl").display()
    )));
    assert!(w[1].contains("no light"));
}

#[test]
fn no_light_is_a_warning_and_emissive_triangles_is_empty() {
    let s = strict("no_light.obj").unwrap();
    assert!(s.emissive_triangles().is_empty());
    assert_eq!(s.warnings.len(), 1);
    assert!(s.warnings[0].starts_with(&format!("{}: no light:", bad("no_light.obj").display())));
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
            Err(e @ SceneError::Sidecar(SidecarError::Parse { .. })) => {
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
        scene
            .warnings
            .iter()
            .any(|w| w.contains("/dev/zero") && w.contains("not a regular file")),
        "{:?}",
        scene.warnings
    );
    let _ = std::fs::remove_dir_all(&dir);
}
