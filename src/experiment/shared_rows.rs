//! Rows shared by the configs of one invocation. A point's row is a
//! function of its identity (the row id: the isac version, the fingerprint
//! of the resolved config without `name` and `[sweep]`, and the point's
//! coordinates, [`crate::experiment::plan::Plan::row_id`]) and of whether
//! it is evaluated on the selection rounds too. Configs that differ only in
//! their names and sweeps (the paper's Fig. 7 and Table I) therefore compute
//! the same rows for the points they share: the first config that evaluates
//! such a point keeps its result here, and the later ones take it instead
//! of simulating the same rounds again.

use std::collections::HashMap;
use std::sync::Mutex;

use crate::experiment::row::PointResult;

/// The point results computed so far in one invocation, by row id and
/// whether the selection rounds were evaluated.
#[derive(Default)]
pub struct SharedRows(Mutex<HashMap<(String, bool), PointResult>>);

impl SharedRows {
    /// The result of the point whose row id is `id`, evaluated on the
    /// selection rounds too when `selecting`, if a config of this
    /// invocation computed it.
    pub fn get(&self, id: &str, selecting: bool) -> Option<PointResult> {
        let held = self.0.lock().expect("shared rows lock");
        held.get(&(id.to_string(), selecting)).cloned()
    }

    /// Keeps `result`, the row `id` as evaluated (per-round values and all),
    /// for the configs that follow.
    pub fn keep(&self, id: &str, selecting: bool, result: &PointResult) {
        let mut held = self.0.lock().expect("shared rows lock");
        held.entry((id.to_string(), selecting))
            .or_insert_with(|| result.clone());
    }
}
