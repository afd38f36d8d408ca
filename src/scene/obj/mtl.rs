//! MTL material libraries, read line by line: a bad line is dropped with a warning naming
//! `path:line` and the rest of its material is kept; unsupported statements and texture
//! options get one warning per kind.

use super::lines::{decode, parse_all, split_lines, strip_bom, strip_comment, Decoded};
use super::problems::Problems;
use crate::scene::texture::{Channel, MapOptions};
use crate::scene::{SceneError, Warning, WarningKind};
use glam::{Vec2, Vec3};
use std::path::Path;

/// MTL colour statements: one or three numbers.
const MTL_COLOURS: &[&str] = &["Ka", "Kd", "Ks", "Ke", "Tf"];
/// MTL scalar statements: one number.
/// (`Pr`, `Pm`: roughness and metalness of the PBR extension of Exocortex and Blender.)
const MTL_SCALARS: &[&str] = &["Ns", "Ni", "d", "Tr", "Pr", "Pm"];

/// Which material slot a texture statement fills.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum MapSlot {
    /// `map_Kd`.
    Diffuse,
    /// `map_Ks`.
    Specular,
    /// `map_d`.
    Alpha,
    /// `bump`, `map_bump`, `map_Bump`.
    Bump,
    /// `norm`.
    Normal,
}

impl MapSlot {
    fn of(keyword: &str) -> Option<MapSlot> {
        Some(match keyword {
            "map_Kd" => MapSlot::Diffuse,
            "map_Ks" => MapSlot::Specular,
            "map_d" => MapSlot::Alpha,
            "bump" | "map_bump" | "map_Bump" => MapSlot::Bump,
            "norm" => MapSlot::Normal,
            _ => return None,
        })
    }

    /// What a material does when its texture cannot be used.
    pub fn fallback(self) -> &'static str {
        match self {
            MapSlot::Diffuse => "keeps its Kd",
            MapSlot::Specular => "keeps its Ks",
            MapSlot::Alpha => "keeps its d",
            MapSlot::Bump | MapSlot::Normal => "keeps its unperturbed shading normals",
        }
    }
}

/// A texture statement: the file as written (relative to the MTL's directory), its options.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct MapStatement {
    pub slot: MapSlot,
    pub keyword: String,
    pub file: String,
    pub line: usize,
    pub options: MapOptions,
}

/// One `newmtl` block's statements (the last of each kind counts).
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct MtlMaterial {
    pub name: String,
    pub kd: Option<Vec3>,
    pub ks: Option<Vec3>,
    pub ke: Option<Vec3>,
    pub tf: Option<Vec3>,
    pub ns: Option<f32>,
    pub ni: Option<f32>,
    pub d: Option<f32>,
    pub tr: Option<f32>,
    pub illum: Option<u8>,
    /// `Pr`: PBR roughness.
    pub pr: Option<f32>,
    /// `Pm`: PBR metalness.
    pub pm: Option<f32>,
    pub maps: Vec<MapStatement>,
}

/// A parsed material library.
#[derive(Debug, Default)]
pub(crate) struct MtlFile {
    /// Materials in file order.
    pub materials: Vec<MtlMaterial>,
    /// Warnings, each about the MTL file.
    pub warnings: Vec<Warning>,
}

/// Parses MTL text. A file that is not text at all (UTF-16, UTF-32) is an `Err`
/// ([`SceneError::Encoding`]). Statements before the first `newmtl` belong to no material and
/// are dropped.
pub(crate) fn parse_mtl(path: &Path, bytes: &[u8]) -> Result<MtlFile, SceneError> {
    let body = strip_bom(path, bytes)?;
    let mut out = MtlFile::default();
    let mut unsupported = Problems::default();
    let mut binary_lines = 0usize;
    let mut latin1 = 0usize;
    let mut current = String::new();
    let mut mat: Option<MtlMaterial> = None;
    for (i, raw) in split_lines(body).into_iter().enumerate() {
        let lineno = i + 1;
        let line = match decode(raw) {
            Decoded::Binary(b, col) => {
                binary_lines += 1;
                if binary_lines == 1 {
                    out.warnings.push(Warning::new(
                        WarningKind::BinaryData,
                        path,
                        Some(lineno),
                        format!("binary data (byte 0x{b:02X} at column {col}); line ignored"),
                    ));
                }
                continue;
            }
            Decoded::Text(t, l1) => {
                latin1 += usize::from(l1);
                t
            }
        };
        let text = strip_comment(&line);
        let toks: Vec<&str> = text.split_whitespace().collect();
        let Some(&kw) = toks.first() else {
            continue;
        };
        let args = &toks[1..];
        let mut warn = |msg: String| {
            out.warnings.push(Warning::new(
                WarningKind::BadMtlStatement,
                path,
                Some(lineno),
                format!(
                    "{msg} in material '{current}'; line ignored, the material keeps its other statements"
                ),
            ));
        };
        // Statements before the first `newmtl` are checked, then dropped.
        let mut scratch = MtlMaterial::default();
        let m = mat.as_mut().unwrap_or(&mut scratch);
        match kw {
            "newmtl" => {
                let name = text.trim_start()["newmtl".len()..].trim();
                let name = if name.is_empty() {
                    out.warnings.push(Warning::new(
                        WarningKind::MissingName,
                        path,
                        Some(lineno),
                        "'newmtl' without a name; its statements are ignored",
                    ));
                    format!("(unnamed material at line {lineno})")
                } else {
                    name.to_string()
                };
                current = name.clone();
                out.materials.extend(mat.take());
                mat = Some(MtlMaterial {
                    name,
                    ..MtlMaterial::default()
                });
            }
            k if MTL_COLOURS.contains(&k) => {
                if args
                    .first()
                    .is_some_and(|a| *a == "spectral" || *a == "xyz")
                {
                    unsupported.add(
                        &format!("unsupported statement '{k} {}' ignored", args[0]),
                        lineno,
                        format!("'{}'", text.trim()),
                    );
                } else if args.len() != 1 && args.len() != 3 {
                    warn(format!(
                        "'{k}' needs 1 or 3 numbers, found {} ('{}')",
                        args.len(),
                        text.trim()
                    ));
                } else {
                    match parse_all(args) {
                        Err((_, msg)) => warn(format!("{msg} in '{}'", text.trim())),
                        Ok(v) => {
                            let v = if v.len() == 1 {
                                Vec3::splat(v[0])
                            } else {
                                Vec3::new(v[0], v[1], v[2])
                            };
                            if k == "Ke" && v.min_element() < 0.0 {
                                out.warnings.push(Warning::new(
                                    WarningKind::NegativeEmission,
                                    path,
                                    Some(lineno),
                                    format!(
                                        "negative emission '{}' in material '{current}' clamped to 0",
                                        text.trim()
                                    ),
                                ));
                            }
                            if (k == "Kd" || k == "Ks")
                                && v.to_array().iter().any(|x| !(0.0..=1.0).contains(x))
                            {
                                out.warnings.push(Warning::new(
                                    WarningKind::ReflectanceClamped,
                                    path,
                                    Some(lineno),
                                    format!(
                                        "reflectance '{}' in material '{current}' outside [0, 1]; clamped",
                                        text.trim()
                                    ),
                                ));
                            }
                            match k {
                                "Kd" => m.kd = Some(v),
                                "Ks" => m.ks = Some(v),
                                "Ke" => m.ke = Some(v),
                                "Tf" => m.tf = Some(v),
                                _ => {} // Ka: checked, not used
                            }
                        }
                    }
                }
            }
            k if MTL_SCALARS.contains(&k) => {
                // `d -halo 0.5`: the halo option is not supported, the value is.
                let vals: Vec<&str> = args.iter().copied().filter(|a| *a != "-halo").collect();
                if vals.len() != args.len() {
                    unsupported.add(
                        &format!("unsupported option '{k} -halo' ignored"),
                        lineno,
                        format!("'{}'", text.trim()),
                    );
                }
                if vals.len() != 1 {
                    warn(format!(
                        "'{k}' needs 1 number, found {} ('{}')",
                        vals.len(),
                        text.trim()
                    ));
                } else {
                    match parse_all(&vals) {
                        Err((_, msg)) => warn(format!("{msg} in '{}'", text.trim())),
                        Ok(v) => match k {
                            "Ns" => m.ns = Some(v[0]),
                            "Ni" => m.ni = Some(v[0]),
                            "d" => m.d = Some(v[0]),
                            "Pr" => m.pr = Some(v[0]),
                            "Pm" => m.pm = Some(v[0]),
                            _ => m.tr = Some(v[0]),
                        },
                    }
                }
            }
            "illum" => match args {
                [a] => match a.parse::<u8>() {
                    Ok(il) if il <= 10 => m.illum = Some(il),
                    _ => warn(format!("'illum' needs a model 0 to 10, found '{a}'")),
                },
                _ => warn(format!("'illum' needs 1 number, found {}", args.len())),
            },
            k if MapSlot::of(k).is_some() => {
                let slot = MapSlot::of(k).unwrap_or(MapSlot::Diffuse);
                let rest = text.trim_start()[k.len()..].trim();
                match parse_map(k, slot, rest, lineno, &mut unsupported) {
                    Err(msg) => warn(msg),
                    Ok(st) => {
                        m.maps.retain(|s| s.slot != slot);
                        m.maps.push(st);
                    }
                }
            }
            k => {
                let k: String = k.chars().take(40).collect();
                unsupported.add(
                    &format!("unsupported statement '{k}' ignored"),
                    lineno,
                    format!("'{}'", text.trim().chars().take(80).collect::<String>()),
                );
            }
        }
    }
    out.materials.extend(mat.take());
    if binary_lines > 1 {
        out.warnings.push(Warning::new(
            WarningKind::BinaryData,
            path,
            None,
            format!("{binary_lines} lines of binary data ignored in all"),
        ));
    }
    if latin1 > 0 {
        out.warnings.push(Warning::new(
            WarningKind::NotUtf8,
            path,
            None,
            format!("{latin1} line(s) not valid UTF-8; read as Latin-1"),
        ));
    }
    out.warnings.extend(unsupported.warnings(path, ""));
    Ok(out)
}

/// The number of arguments a texture option takes: (at least, at most); options whose
/// arguments are words, not numbers, are marked `words`.
fn option_arity(opt: &str) -> Option<(usize, usize, bool)> {
    Some(match opt {
        "-blendu" | "-blendv" | "-cc" | "-clamp" | "-imfchan" | "-type" => (1, 1, true),
        "-bm" | "-boost" | "-texres" => (1, 1, false),
        "-mm" => (1, 2, false),
        "-o" | "-s" | "-t" => (1, 3, false),
        _ => return None,
    })
}

/// Parses the part of a texture statement after its keyword: options, then the file name
/// (the rest of the line: names may contain spaces; surrounding quotes are removed).
fn parse_map(
    keyword: &str,
    slot: MapSlot,
    rest: &str,
    lineno: usize,
    unsupported: &mut Problems,
) -> Result<MapStatement, String> {
    let mut options = MapOptions::default();
    let mut s = rest;
    loop {
        s = s.trim_start();
        if !s.starts_with('-') {
            break;
        }
        let end = s.find(char::is_whitespace).unwrap_or(s.len());
        let opt = &s[..end];
        s = &s[end..];
        let Some((min, max, words)) = option_arity(opt) else {
            // Not an option: a file name starting with '-'.
            s = rest[rest.len() - s.len() - opt.len()..].trim_start();
            break;
        };
        let mut args: Vec<&str> = Vec::new();
        while args.len() < max {
            let t = s.trim_start();
            let end = t.find(char::is_whitespace).unwrap_or(t.len());
            let tok = &t[..end];
            let is_arg = !tok.is_empty()
                && if words {
                    true
                } else {
                    // Numbers, but never the last token (that is the file name).
                    parse_all(&[tok]).is_ok() && !t[end..].trim().is_empty()
                };
            if !is_arg {
                break;
            }
            args.push(tok);
            s = &t[end..];
        }
        if args.len() < min {
            return Err(format!(
                "'{keyword} {opt}' needs {}{} value{}",
                if min == max { "" } else { "at least " },
                min,
                if min == 1 { "" } else { "s" }
            ));
        }
        let nums = || -> Vec<f32> { parse_all(&args).unwrap_or_default() };
        let mut ignored = || {
            unsupported.add(
                &format!("unsupported texture option '{opt}' ignored"),
                lineno,
                format!("'{keyword} {}'", rest.chars().take(80).collect::<String>()),
            );
        };
        match opt {
            "-bm" if slot == MapSlot::Bump => options.bump_multiplier = nums()[0],
            "-s" | "-o" => {
                let v = nums();
                let uv = Vec2::new(
                    v[0],
                    v.get(1)
                        .copied()
                        .unwrap_or(if opt == "-s" { 1.0 } else { 0.0 }),
                );
                if opt == "-s" {
                    options.scale = uv;
                } else {
                    options.offset = uv;
                }
            }
            "-clamp" => match args[0] {
                "on" => options.clamp = true,
                "off" => options.clamp = false,
                a => return Err(format!("'{keyword} -clamp' needs on or off, found '{a}'")),
            },
            "-imfchan" if matches!(slot, MapSlot::Alpha | MapSlot::Bump) => {
                options.channel = Some(match args[0] {
                    "r" => Channel::R,
                    "g" => Channel::G,
                    "b" => Channel::B,
                    "m" => Channel::Alpha,
                    "l" => Channel::Luminance,
                    "z" => {
                        ignored();
                        continue;
                    }
                    a => {
                        return Err(format!(
                            "'{keyword} -imfchan' needs r, g, b, m, l or z, found '{a}'"
                        ))
                    }
                });
            }
            _ => ignored(),
        }
    }
    let file = s.trim();
    let file = file
        .strip_prefix('"')
        .and_then(|f| f.strip_suffix('"'))
        .unwrap_or(file);
    if file.is_empty() {
        return Err(format!("'{keyword}' needs a file name"));
    }
    Ok(MapStatement {
        slot,
        keyword: keyword.to_string(),
        file: file.to_string(),
        line: lineno,
        options,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(text: &str) -> (MtlFile, MtlMaterial) {
        let f = parse_mtl(Path::new("t.mtl"), text.as_bytes()).unwrap();
        let m = f.materials[0].clone();
        (f, m)
    }

    #[test]
    fn texture_statements_with_options_and_spaces() {
        let (f, m) = one(
            "newmtl a\nmap_Kd -s 2 3 -o 0.5 0.25 -clamp on my wood.png\n\
             bump -bm 0.3 -imfchan r h.png\nmap_d alpha.tga\nnorm n.png\nmap_Ks \"s p.jpg\"\n",
        );
        assert!(f.warnings.is_empty(), "{:?}", f.warnings);
        let by = |s: MapSlot| m.maps.iter().find(|x| x.slot == s).unwrap();
        let d = by(MapSlot::Diffuse);
        assert_eq!(d.file, "my wood.png");
        assert_eq!(d.options.scale, Vec2::new(2.0, 3.0));
        assert_eq!(d.options.offset, Vec2::new(0.5, 0.25));
        assert!(d.options.clamp);
        let b = by(MapSlot::Bump);
        assert_eq!((b.file.as_str(), b.options.bump_multiplier), ("h.png", 0.3));
        assert_eq!(b.options.channel, Some(Channel::R));
        assert_eq!(by(MapSlot::Alpha).file, "alpha.tga");
        assert_eq!(by(MapSlot::Normal).file, "n.png");
        assert_eq!(by(MapSlot::Specular).file, "s p.jpg");
        assert_eq!(d.line, 2);
    }

    #[test]
    fn texture_options_unsupported_and_bad() {
        let (f, m) = one(
            "newmtl a\nmap_Kd -mm 0 1 -blendu off a.png\nmap_Ks -t 1 2 b.png\n\
             map_Kd -clamp maybe c.png\nmap_d -s\nmap_bump -bm 2\nmap_Ks -s 2 3.png\n",
        );
        // -mm and -blendu once each (a.png kept), -t once; -clamp typo, two statements
        // without a file: dropped with the line.
        let w = &f.warnings;
        let (bad, unsupported) = (WarningKind::BadMtlStatement, WarningKind::UnsupportedOption);
        let got: Vec<(WarningKind, Option<usize>)> = w.iter().map(|w| (w.kind, w.line)).collect();
        assert_eq!(
            got,
            [
                (bad, Some(4)),
                (bad, Some(5)),
                (bad, Some(6)),
                (unsupported, Some(2)),
                (unsupported, Some(2)),
                (unsupported, Some(3)),
            ],
            "{w:#?}"
        );
        assert!(w.iter().all(|w| w.file == Path::new("t.mtl")));
        for (w, what) in w
            .iter()
            .zip(["-clamp", "-s", "-bm", "-mm", "-blendu", "-t"])
        {
            assert!(w.message.contains(&format!("{what}'")), "{w}");
        }
        assert_eq!(m.maps.len(), 2);
        assert_eq!(m.maps[0].file, "a.png");
        // `-s 2 3.png`: the last token is the file, not a number.
        assert_eq!(m.maps[1].file, "3.png");
        assert_eq!(m.maps[1].options.scale, Vec2::new(2.0, 1.0));
    }

    #[test]
    fn values_before_newmtl_and_repeated_statements() {
        let f = parse_mtl(
            Path::new("t.mtl"),
            b"Kd 1 0 0\nnewmtl a\nKd 0.2\nKd 0.3 0.4 0.5\nTr 0.25\nnewmtl b\nd 0.5\n",
        )
        .unwrap();
        assert_eq!(f.materials.len(), 2);
        assert_eq!(f.materials[0].kd, Some(Vec3::new(0.3, 0.4, 0.5)));
        assert_eq!(f.materials[0].tr, Some(0.25));
        assert_eq!(f.materials[1].d, Some(0.5));
        assert_eq!(f.materials[1].kd, None);
    }
}
