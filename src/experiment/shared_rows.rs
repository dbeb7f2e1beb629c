//! Rows shared by the configs of one invocation. A point's row is a
//! function of the isac version, the fingerprint of the resolved config
//! without `name` and `[sweep]` (both in its row id,
//! [`crate::experiment::plan::Plan::row_id`]), the point itself (every
//! coordinate, the link's loss, delay and threshold among them, which the
//! row id leaves out) and whether it is evaluated on the selection rounds
//! too. Configs that differ only in their names and sweeps (the paper's
//! Fig. 7 and Table I) therefore compute the same rows for the points they
//! share: the first config that evaluates such a point keeps its result
//! here, and the later ones take it instead of simulating the same rounds
//! again.

use std::collections::HashMap;
use std::sync::Mutex;

use crate::base::point::Point;
use crate::experiment::row::PointResult;

/// What a shared row is a function of: the row id (version and
/// fingerprint), the point and whether its selection rounds are evaluated.
type Key = (String, Point, bool);

/// The point results computed so far in one invocation, by [`Key`].
#[derive(Default)]
pub struct SharedRows(Mutex<HashMap<Key, PointResult>>);

impl SharedRows {
    /// The result of `point`, whose row id is `id`, evaluated on the
    /// selection rounds too when `selecting`, if a config of this
    /// invocation computed it.
    pub fn get(&self, id: &str, point: &Point, selecting: bool) -> Option<PointResult> {
        let held = self.0.lock().expect("shared rows lock");
        held.get(&(id.to_string(), point.clone(), selecting)).cloned()
    }

    /// Keeps `result`, `point` (row id `id`) as evaluated, per-round values
    /// and all, for the configs that follow.
    pub fn keep(&self, id: &str, point: &Point, selecting: bool, result: &PointResult) {
        let mut held = self.0.lock().expect("shared rows lock");
        held.entry((id.to_string(), point.clone(), selecting))
            .or_insert_with(|| result.clone());
    }
}
