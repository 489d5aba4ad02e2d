//! Model metadata as the jobs stamp it: created now, or at `SOURCE_DATE_EPOCH` when that
//! is set, so that equal inputs give byte-identical model files (training time is then
//! recorded as 0).

use std::time::Instant;

use crate::model::ModelMeta;

/// `SOURCE_DATE_EPOCH` (reproducible builds' convention), when set to a number.
pub fn source_date_epoch() -> Option<u64> {
    std::env::var("SOURCE_DATE_EPOCH")
        .ok()
        .and_then(|s| s.trim().parse::<u64>().ok())
}

/// Metadata created now (or at `SOURCE_DATE_EPOCH`), with the time spent since
/// `started` (0 under `SOURCE_DATE_EPOCH`).
pub fn model_meta(started: Instant) -> ModelMeta {
    let mut meta = ModelMeta::now();
    match source_date_epoch() {
        Some(t) => {
            meta.created_unix_seconds = t;
            meta.training_seconds = 0.0;
        }
        None => meta.training_seconds = started.elapsed().as_secs_f64(),
    }
    meta
}
