//! Work units of a shared render: runs of whole 16x16 tiles in tile order, so each unit is one
//! contiguous range of pixel ordinals (`render_pixels`) and a compact patch of the image whose
//! camera and secondary rays are coherent.

use clustray::render::tiles::TILE;
use std::ops::Range;

/// How units go to ranks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Schedule {
    /// Rank 0 hands units out in order as ranks finish them (two in hand per rank).
    Dynamic,
    /// Unit `u` goes to rank `u mod ranks`, fixed before the render.
    Static,
}

impl Schedule {
    /// The flag value.
    pub fn as_str(self) -> &'static str {
        match self {
            Schedule::Dynamic => "dynamic",
            Schedule::Static => "static",
        }
    }
}

/// Units wanted per rank when their size is derived: enough for the dynamic schedule to even
/// out cost that varies across the image, and for interleaving to spread it.
const UNITS_PER_RANK: usize = 8;

/// The image's units: unit `u` holds ordinals `starts[u]..starts[u + 1]`.
#[derive(Clone, Debug)]
pub struct Plan {
    starts: Vec<usize>,
    /// Tiles per unit (the last unit may hold fewer).
    pub unit_tiles: usize,
}

/// The ordinal where each tile starts, in tile order (bands of `TILE` rows, tiles left to
/// right), plus the pixel count at the end.
fn tile_starts(width: u32, height: u32) -> Vec<usize> {
    let (w, h, t) = (width as usize, height as usize, TILE as usize);
    let mut starts = Vec::with_capacity(w.div_ceil(t) * h.div_ceil(t) + 1);
    let mut q = 0usize;
    for y in (0..h).step_by(t) {
        let band_h = (h - y).min(t);
        for x in (0..w).step_by(t) {
            starts.push(q);
            q += band_h * (w - x).min(t);
        }
    }
    starts.push(q);
    starts
}

impl Plan {
    /// Units of `unit_tiles` tiles (at least 1).
    pub fn new(width: u32, height: u32, unit_tiles: usize) -> Plan {
        let unit_tiles = unit_tiles.max(1);
        let tiles = tile_starts(width, height);
        let n = tiles.len() - 1;
        let mut starts: Vec<usize> = (0..n).step_by(unit_tiles).map(|i| tiles[i]).collect();
        starts.push(tiles[n]);
        Plan { starts, unit_tiles }
    }

    /// Tiles per unit for an image of `width x height` at `spp`, shared by `ranks`: about
    /// [`UNITS_PER_RANK`] units per rank, each at most `max_paths` paths (one pass of the
    /// renderer) and, when `big_streams` (the clustered order, whose clusters grow with the
    /// stream), at least `min_paths` paths.
    pub fn auto_unit_tiles(
        width: u32,
        height: u32,
        spp: u32,
        ranks: usize,
        max_paths: usize,
        min_paths: Option<usize>,
    ) -> usize {
        let tile_px = (TILE * TILE) as usize;
        let tiles = tile_starts(width, height).len() - 1;
        let tile_paths = tile_px * spp.max(1) as usize;
        let cap = (max_paths / tile_paths).max(1);
        let mut per_unit = tiles.div_ceil(ranks.max(1) * UNITS_PER_RANK).max(1);
        if let Some(min) = min_paths {
            per_unit = per_unit.max(min.div_ceil(tile_paths));
        }
        per_unit = per_unit.min(cap);
        per_unit.min(tiles.max(1))
    }

    /// Number of units.
    pub fn len(&self) -> usize {
        self.starts.len() - 1
    }

    /// The ordinals of unit `u`.
    pub fn range(&self, u: usize) -> Range<usize> {
        self.starts[u]..self.starts[u + 1]
    }

    /// Pixels in the image.
    pub fn pixels(&self) -> usize {
        self.starts[self.len()]
    }

    /// The units of `rank` under the static schedule, in order.
    pub fn static_units(&self, rank: usize, ranks: usize) -> impl Iterator<Item = usize> {
        (rank..self.len()).step_by(ranks.max(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clustray::render::TileOrder;

    #[test]
    fn units_are_whole_tiles_covering_the_image() {
        for (w, h, ut) in [
            (1, 1, 1),
            (16, 16, 1),
            (40, 33, 1),
            (40, 33, 2),
            (100, 7, 3),
        ] {
            let p = Plan::new(w, h, ut);
            let order = TileOrder::new(w, h);
            assert_eq!(p.pixels(), order.pixels());
            let mut next = 0;
            for u in 0..p.len() {
                let r = p.range(u);
                assert_eq!(r.start, next);
                assert!(!r.is_empty());
                next = r.end;
                // A unit starts at a tile's corner.
                let (x, y) = order.pixel(r.start);
                assert!(
                    x % TILE == 0 && y % TILE == 0,
                    "{w}x{h} unit {u} at {x},{y}"
                );
            }
            assert_eq!(next, p.pixels());
        }
        // 40x33: 3 x 3 tiles; units of 2 tiles -> 5 units, the last of one tile (8x1 pixels).
        let p = Plan::new(40, 33, 2);
        assert_eq!(p.len(), 5);
        assert_eq!(p.range(4).len(), 8);
    }

    #[test]
    fn static_units_interleave() {
        let p = Plan::new(64, 64, 1);
        let all: Vec<Vec<usize>> = (0..3).map(|r| p.static_units(r, 3).collect()).collect();
        assert_eq!(all[0], vec![0, 3, 6, 9, 12, 15]);
        assert_eq!(all[2], vec![2, 5, 8, 11, 14]);
        let mut every: Vec<usize> = all.concat();
        every.sort();
        assert_eq!(every, (0..16).collect::<Vec<_>>());
    }

    #[test]
    fn auto_unit_size() {
        // 4K at 16 spp on 64 ranks: 32400 tiles / 512 units -> 64 tiles (262144 paths).
        assert_eq!(Plan::auto_unit_tiles(3840, 2160, 16, 64, 1 << 20, None), 64);
        // A pass bounds a unit: at 1024 spp one tile is 262144 paths, four fill a pass.
        assert_eq!(Plan::auto_unit_tiles(3840, 2160, 1024, 2, 1 << 20, None), 4);
        assert_eq!(Plan::auto_unit_tiles(3840, 2160, 4096, 2, 1 << 20, None), 1);
        // The clustered order wants big streams even when that means fewer units.
        assert_eq!(
            Plan::auto_unit_tiles(512, 512, 4, 3, 1 << 20, Some(1 << 18)),
            256
        );
        // A small image still gives every rank units.
        assert_eq!(Plan::auto_unit_tiles(64, 64, 4, 3, 1 << 20, None), 1);
    }
}
