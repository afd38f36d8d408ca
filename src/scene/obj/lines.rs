//! Line hygiene shared by the OBJ and MTL parsers: encodings, line splitting, decoding, comments,
//! and the number policy (what a coordinate may be).

use crate::scene::SceneError;
use std::path::Path;

/// Largest accepted coordinate magnitude. Ray tracing squares coordinates (cross products,
/// squared lengths); beyond 1e18 those overflow f32 (max 3.4e38).
pub(crate) const MAX_COORD: f32 = 1.0e18;

// ---------------------------------------------------------------------------------------------
// Text decoding

/// Checks the byte-order mark and obvious wide encodings; returns the bytes without a UTF-8
/// BOM.
pub(crate) fn strip_bom<'a>(path: &Path, bytes: &'a [u8]) -> Result<&'a [u8], SceneError> {
    let enc = |what: &str| SceneError::Encoding {
        path: path.to_path_buf(),
        message: format!(
            "{what}; convert to UTF-8 (e.g. iconv -f {what_short} -t UTF-8)",
            what_short = what.split_whitespace().next().unwrap_or("UTF-16")
        ),
    };
    if bytes.starts_with(&[0xFF, 0xFE, 0, 0]) || bytes.starts_with(&[0, 0, 0xFE, 0xFF]) {
        return Err(enc("UTF-32 encoded"));
    }
    if bytes.starts_with(&[0xFF, 0xFE]) || bytes.starts_with(&[0xFE, 0xFF]) {
        return Err(enc("UTF-16 encoded"));
    }
    // UTF-16 without BOM: ASCII text with every other byte zero.
    let head = &bytes[..bytes.len().min(256)];
    if head.len() >= 8 {
        let even_zero = head.iter().step_by(2).filter(|&&b| b == 0).count();
        let odd_zero = head.iter().skip(1).step_by(2).filter(|&&b| b == 0).count();
        let half = head.len() / 2;
        if (odd_zero * 10 >= half * 9 && even_zero == 0)
            || (even_zero * 10 >= half * 9 && odd_zero == 0)
        {
            return Err(enc("UTF-16 encoded (no byte-order mark)"));
        }
    }
    Ok(bytes.strip_prefix(&[0xEF, 0xBB, 0xBF]).unwrap_or(bytes))
}

/// The line separator: `\n`, or `\r` for old Mac files that have no `\n` at all.
pub(crate) fn separator(bytes: &[u8]) -> u8 {
    if !bytes.contains(&b'\n') && bytes.contains(&b'\r') {
        b'\r'
    } else {
        b'\n'
    }
}

/// The line starting at `pos`: its bytes without the separator and without one trailing `\r`,
/// the position after it, and whether a separator ended it (false only for a last line
/// without newline).
#[inline]
pub(crate) fn line_at(bytes: &[u8], pos: usize, sep: u8) -> (&[u8], usize, bool) {
    let rest = &bytes[pos..];
    let (line, next, ended) = match rest.iter().position(|&b| b == sep) {
        Some(i) => (&rest[..i], pos + i + 1, true),
        None => (rest, bytes.len(), false),
    };
    (line.strip_suffix(b"\r").unwrap_or(line), next, ended)
}

/// Splits into lines on the [`separator`], dropping one trailing `\r` per line.
pub(crate) fn split_lines(bytes: &[u8]) -> Vec<&[u8]> {
    let sep = separator(bytes);
    let mut lines = Vec::new();
    let mut pos = 0;
    while pos < bytes.len() {
        let (line, next, _) = line_at(bytes, pos, sep);
        lines.push(line);
        pos = next;
    }
    lines
}

/// A decoded line, or why it is not text.
pub(crate) enum Decoded<'a> {
    /// The text, and whether it was read as Latin-1 (not valid UTF-8).
    Text(std::borrow::Cow<'a, str>, bool),
    /// A control byte and its 1-based column.
    Binary(u8, usize),
}

/// True for the bytes that make a line binary data: controls other than tab, VT and FF.
#[inline]
pub(crate) fn is_binary_byte(b: u8) -> bool {
    (b < 0x20 && !matches!(b, b'\t' | 0x0B | 0x0C)) || b == 0x7F
}

/// Decodes one line: UTF-8, else Latin-1 (flag set); control bytes mean binary data.
pub(crate) fn decode(line: &[u8]) -> Decoded<'_> {
    if let Some(col) = line.iter().position(|&b| is_binary_byte(b)) {
        return Decoded::Binary(line[col], col + 1);
    }
    match std::str::from_utf8(line) {
        Ok(s) => Decoded::Text(s.into(), false),
        Err(_) => Decoded::Text(
            line.iter().map(|&b| b as char).collect::<String>().into(),
            true,
        ),
    }
}

/// Removes a `#` comment that starts a token (`v 1 2 3 # note`).
pub(crate) fn strip_comment(line: &str) -> &str {
    let b = line.as_bytes();
    for (i, &c) in b.iter().enumerate() {
        if c == b'#' && (i == 0 || b[i - 1].is_ascii_whitespace()) {
            return &line[..i];
        }
    }
    line
}

/// The whitespace `str::split_whitespace` splits ASCII text on (tab, VT, FF, space; line ends
/// never occur inside a line).
#[inline]
pub(crate) fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | 0x0B | 0x0C)
}

// ---------------------------------------------------------------------------------------------
// Numbers

/// Why a token is not a usable number.
#[derive(Debug)]
pub(crate) enum NumError {
    Parse,
    NonFinite,
    Enormous,
}

/// Parses a coordinate: `f32::from_str`'s grammar and rounding, then the policy (finite,
/// |x| <= [`MAX_COORD`]).
pub(crate) fn parse_num(tok: &str) -> Result<f32, NumError> {
    if let Some(v) = fast_f32(tok.as_bytes()) {
        return Ok(v); // always finite and below 2^53
    }
    let v: f32 = tok.parse().map_err(|_| NumError::Parse)?;
    if !v.is_finite() {
        Err(NumError::NonFinite)
    } else if v.abs() > MAX_COORD {
        Err(NumError::Enormous)
    } else {
        Ok(v)
    }
}

/// The problem kind and message for a token that failed [`parse_num`].
pub(crate) fn num_message(tok: &str, e: &NumError) -> (&'static str, String) {
    match e {
        NumError::Parse => ("bad number", format!("bad number '{tok}'")),
        NumError::NonFinite => (
            "non-finite number",
            format!("non-finite number '{tok}' (NaN or infinity)"),
        ),
        NumError::Enormous => (
            "enormous coordinate",
            format!("enormous coordinate '{tok}' (|x| > 1e18 overflows f32 ray arithmetic)"),
        ),
    }
}

/// Parses every token, giving the problem kind and message of the first bad one.
pub(crate) fn parse_all(toks: &[&str]) -> Result<Vec<f32>, (&'static str, String)> {
    toks.iter()
        .map(|t| parse_num(t).map_err(|e| num_message(t, &e)))
        .collect()
}

/// Powers of ten exactly representable in f64.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// The plain decimals OBJ files are made of (`-0.0378297`, `946.887512`, `5.`, `.5`), parsed to
/// exactly the f32 that `f32::from_str` gives, or `None` for anything else (exponents, many
/// digits, `nan`...), which the caller hands to `f32::from_str`.
///
/// Clinger's fast path: with at most 2^53 as the digits and at most 22 decimals, both are exact
/// f64 and one division rounds correctly to f64; rounding that to f32 is correct too unless
/// the f64 lies exactly halfway between two f32 (then the exact value may not), which is
/// refused.
#[inline]
pub(crate) fn fast_f32(t: &[u8]) -> Option<f32> {
    let (neg, body) = match t.first()? {
        b'-' => (true, &t[1..]),
        b'+' => (false, &t[1..]),
        _ => (false, t),
    };
    let mut w: u64 = 0;
    let mut digits = 0u32;
    let mut decimals = 0usize;
    let mut dot = false;
    for &b in body {
        match b {
            b'0'..=b'9' => {
                digits += 1;
                if digits > 19 {
                    return None;
                }
                w = w * 10 + u64::from(b - b'0');
                decimals += usize::from(dot);
            }
            b'.' if !dot => dot = true,
            _ => return None,
        }
    }
    if digits == 0 || w > 1 << 53 || decimals >= POW10.len() {
        return None;
    }
    let d = w as f64 / POW10[decimals];
    // f64 keeps 29 more mantissa bits than f32: exactly `1000...0` in them is a tie.
    if d.to_bits() & 0x1FFF_FFFF == 0x1000_0000 {
        return None;
    }
    let f = d as f32;
    Some(if neg { -f } else { f })
}

/// A face index as written in the canonical forms (`12`, `-3`): no sign other than `-`, no
/// leading zero, not 0, within i32. `None` otherwise (the slow path then checks it).
#[inline]
pub(crate) fn fast_index(t: &[u8]) -> Option<i32> {
    let (neg, body) = match t.first()? {
        b'-' => (true, &t[1..]),
        _ => (false, t),
    };
    match body.first()? {
        b'1'..=b'9' => {}
        _ => return None,
    }
    if body.len() > 10 {
        return None;
    }
    let mut v: i64 = 0;
    for &b in body {
        if !b.is_ascii_digit() {
            return None;
        }
        v = v * 10 + i64::from(b - b'0');
    }
    if v > i64::from(i32::MAX) {
        return None;
    }
    Some(if neg { -(v as i32) } else { v as i32 })
}

/// A face corner in one of the canonical forms `v`, `v/vt`, `v//vn`, `v/vt/vn` with
/// [`fast_index`] indices; 0 stands for an absent index.
#[inline]
pub(crate) fn fast_corner(t: &[u8]) -> Option<[i32; 3]> {
    // Cut at the slashes by hand (the common `v`, `v/vt/vn` in one pass).
    let mut cut = [t.len(); 2];
    let mut slashes = 0usize;
    for (i, &b) in t.iter().enumerate() {
        if b == b'/' {
            if slashes == 2 {
                return None;
            }
            cut[slashes] = i;
            slashes += 1;
        }
    }
    let v = fast_index(&t[..cut[0]])?;
    match slashes {
        0 => Some([v, 0, 0]),
        1 => Some([v, fast_index(&t[cut[0] + 1..])?, 0]),
        _ => {
            let a = &t[cut[0] + 1..cut[1]];
            let vt = if a.is_empty() { 0 } else { fast_index(a)? };
            Some([v, vt, fast_index(&t[cut[1] + 1..])?])
        }
    }
}

/// Writes a canonical corner back as text (`v`, `v/vt`, `v//vn`, `v/vt/vn`), as it was written.
pub(crate) fn corner_text(c: [i32; 3]) -> String {
    match c {
        [v, 0, 0] => format!("{v}"),
        [v, t, 0] => format!("{v}/{t}"),
        [v, 0, n] => format!("{v}//{n}"),
        [v, t, n] => format!("{v}/{t}/{n}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn number_policy() {
        assert!(matches!(parse_num("1.0e"), Err(NumError::Parse)));
        assert!(matches!(parse_num("3.1+e2"), Err(NumError::Parse)));
        assert!(matches!(parse_num("nan"), Err(NumError::NonFinite)));
        assert!(matches!(parse_num("-inf"), Err(NumError::NonFinite)));
        assert!(matches!(parse_num("1e39"), Err(NumError::NonFinite)));
        assert!(matches!(parse_num("2e18"), Err(NumError::Enormous)));
        assert_eq!(parse_num("1e18").ok(), Some(1e18));
        assert_eq!(parse_num("-.5").ok(), Some(-0.5));
        assert_eq!(parse_num("5.").ok(), Some(5.0));
        assert_eq!(parse_num("+2E-3").ok(), Some(0.002));
        assert!(matches!(parse_num("."), Err(NumError::Parse)));
        assert!(matches!(parse_num("-"), Err(NumError::Parse)));
        assert!(matches!(parse_num("1.2.3"), Err(NumError::Parse)));
    }

    /// The fast path gives bit for bit what `f32::from_str` gives, on random decimals of every
    /// length and on values next to f32 ties.
    #[test]
    fn fast_f32_matches_std() {
        let mut x: u64 = 0x2545_F491_4F6C_DD1D;
        let mut rnd = |n: u64| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x % n
        };
        let mut checked = 0;
        for _ in 0..200_000 {
            let int_digits = rnd(10) as usize;
            let frac_digits = rnd(14) as usize;
            let mut s = String::new();
            match rnd(3) {
                0 => s.push('-'),
                1 if rnd(4) == 0 => s.push('+'),
                _ => {}
            }
            for _ in 0..int_digits {
                s.push((b'0' + rnd(10) as u8) as char);
            }
            if frac_digits > 0 || rnd(2) == 0 {
                s.push('.');
            }
            for _ in 0..frac_digits {
                s.push((b'0' + rnd(10) as u8) as char);
            }
            if let Some(f) = fast_f32(s.as_bytes()) {
                checked += 1;
                let std = s.parse::<f32>().ok().map(f32::to_bits);
                assert_eq!(Some(f.to_bits()), std, "'{s}'");
            }
        }
        assert!(checked > 150_000, "{checked}");
        // Decimal expansions of f32 ties (f32 midpoints) and their neighbours.
        for bits in [
            0x3F80_0000u32,
            0x4B00_0000,
            0x3DCC_CCCD,
            0x4479_C000,
            0x3A83_126F,
        ] {
            let lo = f32::from_bits(bits) as f64;
            let hi = f32::from_bits(bits + 1) as f64;
            let mid = (lo + hi) / 2.0;
            for v in [mid, mid + mid * 1e-15, mid - mid * 1e-15] {
                for prec in [6, 9, 12, 15] {
                    let s = format!("{v:.prec$}");
                    if let Some(f) = fast_f32(s.as_bytes()) {
                        assert_eq!(f.to_bits(), s.parse::<f32>().unwrap().to_bits(), "'{s}'");
                    }
                }
            }
        }
        assert_eq!(fast_f32(b"-0").map(f32::to_bits), Some((-0.0f32).to_bits()));
        assert_eq!(fast_f32(b"1e5"), None);
        assert_eq!(fast_f32(b"nan"), None);
        assert_eq!(fast_f32(b""), None);
    }

    #[test]
    fn canonical_corners() {
        assert_eq!(fast_corner(b"12"), Some([12, 0, 0]));
        assert_eq!(fast_corner(b"1/2"), Some([1, 2, 0]));
        assert_eq!(fast_corner(b"1//3"), Some([1, 0, 3]));
        assert_eq!(fast_corner(b"-1/-2/-3"), Some([-1, -2, -3]));
        for odd in [
            &b"0"[..],
            b"01",
            b"+1",
            b"1/",
            b"1/2/",
            b"1/2/3/4",
            b"/1",
            b"1//",
            b"2147483648",
            b"1a",
            b"",
        ] {
            assert_eq!(fast_corner(odd), None, "{}", String::from_utf8_lossy(odd));
        }
        assert_eq!(fast_index(b"2147483647"), Some(i32::MAX));
        for c in [[5, 0, 0], [5, 6, 0], [5, 0, 7], [-5, 6, -7]] {
            assert_eq!(fast_corner(corner_text(c).as_bytes()), Some(c));
        }
    }

    #[test]
    fn lines_split_like_the_text() {
        assert_eq!(split_lines(b"a\nb\n"), vec![&b"a"[..], b"b"]);
        assert_eq!(split_lines(b"a\r\nb"), vec![&b"a"[..], b"b"]);
        assert_eq!(split_lines(b"a\rb\r"), vec![&b"a"[..], b"b"]);
        assert_eq!(split_lines(b"\n"), vec![&b""[..]]);
        assert!(split_lines(b"").is_empty());
    }
}
