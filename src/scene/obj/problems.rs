//! Problems grouped by kind, each with its count and first lines, mergeable: chunks of a file
//! collect their own and are merged in file order into what one pass over the whole file
//! would have collected.

use crate::scene::{Warning, WarningKind};
use std::collections::HashMap;
use std::path::Path;

/// How many line numbers a grouped warning or error lists.
pub(crate) const LIST_LINES: usize = 5;

/// How many distinct problem kinds get their own warning (garbage text has many).
pub(crate) const MAX_GROUPS: usize = 16;

/// How many kinds one chunk keeps apart before folding the rest into "other problems" (only
/// garbage reaches it; below it, merged chunks equal one pass over the file exactly).
pub(crate) const MAX_CHUNK_GROUPS: usize = 1024;

/// The kind problems past the group limit are counted under.
const OTHER: &str = "other problems";

/// The [`WarningKind`] of the problems grouped under `label` (the group's kind as its warning
/// names it: "bad number", "unsupported statement 'curv' ignored"...).
pub(crate) fn warning_kind(label: &str) -> WarningKind {
    match label {
        "bad number" => WarningKind::BadNumber,
        "non-finite number" => WarningKind::NonFiniteNumber,
        "enormous coordinate" => WarningKind::EnormousCoordinate,
        "bad vertex" => WarningKind::BadVertex,
        "bad texture coordinate" => WarningKind::BadTextureCoordinate,
        "bad normal" => WarningKind::BadNormal,
        "bad face" => WarningKind::BadFace,
        "index 0" => WarningKind::IndexZero,
        "index out of range" => WarningKind::IndexOutOfRange,
        super::faces::SKIPPED_VERTEX => WarningKind::FaceUsesSkippedVertex,
        "binary data" => WarningKind::BinaryData,
        "statement without a name" => WarningKind::MissingName,
        "face with fewer than 3 vertices ignored" => WarningKind::ShortFace,
        "degenerate (zero-area) triangle dropped" => WarningKind::DegenerateTriangle,
        "polygon triangulated as a fan" => WarningKind::FanTriangulation,
        l if l.starts_with("unsupported statement ") => WarningKind::UnsupportedStatement,
        l if l.starts_with("unsupported option ")
            || l.starts_with("unsupported texture option ") =>
        {
            WarningKind::UnsupportedOption
        }
        _ => WarningKind::OtherProblems,
    }
}

/// A group of problems of one kind.
#[derive(Debug, Clone)]
pub(crate) struct Group {
    pub kind: String,
    pub count: u64,
    /// The first [`LIST_LINES`] lines with their messages, in line order.
    pub first: Vec<(usize, String)>,
}

/// Problems found so far, grouped by kind, in order of first appearance.
#[derive(Debug, Clone)]
pub(crate) struct Problems {
    pub groups: Vec<Group>,
    index: HashMap<String, usize>,
    cap: usize,
}

impl Default for Problems {
    fn default() -> Self {
        Problems::with_cap(MAX_GROUPS)
    }
}

impl Problems {
    /// Problems keeping at most `cap` kinds apart.
    pub fn with_cap(cap: usize) -> Problems {
        Problems {
            groups: Vec::new(),
            index: HashMap::new(),
            cap,
        }
    }

    /// The group for `kind`, made if new (or "other problems" once `cap` kinds exist).
    fn group(&mut self, kind: &str) -> &mut Group {
        let i = match self.index.get(kind) {
            Some(&i) => i,
            None => {
                let kind = if self.groups.len() >= self.cap {
                    OTHER
                } else {
                    kind
                };
                match self.index.get(kind) {
                    Some(&i) => i,
                    None => {
                        self.groups.push(Group {
                            kind: kind.to_string(),
                            count: 0,
                            first: Vec::new(),
                        });
                        self.index.insert(kind.to_string(), self.groups.len() - 1);
                        self.groups.len() - 1
                    }
                }
            }
        };
        &mut self.groups[i]
    }

    /// Adds a problem; `message` is only called for the lines that are listed.
    pub fn add_with(&mut self, kind: &str, line: usize, message: impl FnOnce() -> String) {
        let g = self.group(kind);
        g.count += 1;
        if g.first.len() < LIST_LINES {
            g.first.push((line, message()));
        }
    }

    /// Adds a problem.
    pub fn add(&mut self, kind: &str, line: usize, message: String) {
        self.add_with(kind, line, || message);
    }

    /// Adds the problems of a later part of the file: `groups` in their order of first
    /// appearance (all lines after those already here), with lines offset by `line_base`.
    pub fn absorb<'g>(&mut self, groups: impl IntoIterator<Item = &'g Group>, line_base: usize) {
        for g in groups {
            let dst = self.group(&g.kind);
            dst.count += g.count;
            dst.first
                .extend(g.first.iter().map(|(l, m)| (l + line_base, m.clone())));
            // Kinds folded together interleave: keep the earliest lines.
            dst.first.sort_by_key(|(l, _)| *l);
            dst.first.truncate(LIST_LINES);
        }
    }

    /// Total number of problems.
    pub fn total(&self) -> u64 {
        self.groups.iter().map(|g| g.count).sum()
    }

    /// The earliest problem (by line).
    pub fn first(&self) -> Option<&(usize, String)> {
        self.groups
            .iter()
            .filter_map(|g| g.first.first())
            .min_by_key(|(l, _)| *l)
    }

    /// Removes the groups of `kind`.
    pub fn remove(&mut self, kind: &str) {
        self.groups.retain(|g| g.kind != kind);
        self.index = self
            .groups
            .iter()
            .enumerate()
            .map(|(i, g)| (g.kind.clone(), i))
            .collect();
    }

    /// One warning per kind: `PATH:LINE: KIND: N lines (lines a, b, ...)CONSEQUENCE; first:
    /// MESSAGE`.
    pub fn warnings(&self, path: &Path, consequence: &str) -> Vec<Warning> {
        self.groups
            .iter()
            .map(|g| {
                let lines: Vec<String> = g.first.iter().map(|(l, _)| l.to_string()).collect();
                let more = if g.count > g.first.len() as u64 {
                    ", ..."
                } else {
                    ""
                };
                let first = g.first.first().map(|(_, m)| m.as_str()).unwrap_or("");
                Warning::new(
                    warning_kind(&g.kind),
                    path,
                    Some(g.first.first().map(|(l, _)| *l).unwrap_or(0)),
                    format!(
                        "{}: {} line{} (line{} {}{more}){consequence}; first: {first}",
                        g.kind,
                        g.count,
                        if g.count == 1 { "" } else { "s" },
                        if g.first.len() == 1 { "" } else { "s" },
                        lines.join(", "),
                    ),
                )
            })
            .collect()
    }
}

/// The groups of several collections of the same part of a file (kinds disjoint between
/// them), in order of first appearance.
pub(crate) fn interleave<'g>(parts: &[&'g Problems]) -> Vec<&'g Group> {
    let mut all: Vec<&Group> = parts.iter().flat_map(|p| p.groups.iter()).collect();
    all.sort_by_key(|g| g.first.first().map_or(usize::MAX, |(l, _)| *l));
    all
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Adding line by line, or per part and merging the parts, gives the same groups; also
    /// past the group limit.
    #[test]
    fn merged_parts_equal_one_pass() {
        let mut x: u64 = 7;
        let mut rnd = |n: u64| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x % n
        };
        for kinds in [3u64, 40] {
            let mut events: Vec<(String, usize)> = Vec::new();
            for l in 1..=400 {
                if rnd(3) == 0 {
                    events.push((format!("kind {}", rnd(kinds)), l));
                }
            }
            let mut one = Problems::default();
            for (k, l) in &events {
                one.add(k, *l, format!("m{l}"));
            }
            let mut merged = Problems::default();
            for part in events.chunks(7) {
                let base = part[0].1 - 1;
                let mut p = Problems::with_cap(MAX_CHUNK_GROUPS);
                for (k, l) in part {
                    p.add(k, l - base, format!("m{l}"));
                }
                merged.absorb(&p.groups, base);
            }
            let show = |p: &Problems| {
                p.groups
                    .iter()
                    .map(|g| (g.kind.clone(), g.count, g.first.clone()))
                    .collect::<Vec<_>>()
            };
            assert_eq!(show(&one), show(&merged));
            if kinds > 16 {
                assert_eq!(one.groups.len(), MAX_GROUPS + 1);
            }
        }
    }
}
