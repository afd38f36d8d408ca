//! Checks shared by clustray's fuzz targets (`fuzz_targets/`) and the replay of their crashes
//! in `tests/fuzz_regressions.rs`, which includes these files by path.

pub mod order;
pub mod scene;
pub mod sidecar;
