//! `isac merge OUT/<name>`: joins the shards `OUT/<name>.shard-I-of-N.csv`
//! of a sweep into `OUT/<name>.csv` and `OUT/<name>.json`, the files an
//! unsharded run writes (rows in sweep order, best splits marked; only the
//! `seconds` column differs).
//!
//! Every shard is checked before anything is written: all shards of one
//! split (the same N), each finished (its manifest written), of the same
//! config and isac version as the others and as this binary, every row
//! valid (see [`crate::experiment::journal`]), and every point of the sweep in exactly
//! one shard. A failure names the shards and points concerned.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use crate::base::error::{Error, Result};
use crate::experiment::plan::Shard;
use clap::Args;

use crate::app::run;
use crate::base::progress::Progress;
use crate::experiment::row::PointResult;
use crate::experiment::{journal, search};
use crate::output::manifest::{self, Manifest};

/// Arguments of `isac merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The results to assemble, as OUT/<name> (the shards are OUT/<name>.shard-I-of-N.csv).
    #[arg(required = true, value_name = "OUT/NAME")]
    pub prefixes: Vec<PathBuf>,
}

/// `isac merge`: joins each sweep's shards.
pub fn command(args: &MergeArgs, progress: &Progress) -> Result<()> {
    for prefix in &args.prefixes {
        let r = merge(prefix)?;
        progress.log(&format!(
            "merged {} shards: {} rows -> {}, {}",
            r.shards,
            r.rows,
            r.csv_path.display(),
            r.manifest_path.display()
        ));
    }
    Ok(())
}

/// What a merge wrote.
#[derive(Debug)]
pub struct MergeReport {
    /// The merged CSV.
    pub csv_path: PathBuf,
    /// The merged manifest.
    pub manifest_path: PathBuf,
    /// Rows written.
    pub rows: usize,
    /// Shards merged.
    pub shards: usize,
}

/// A finished shard's manifest.
struct Finished<'a> {
    path: &'a Path,
    manifest: Manifest,
}

/// A shard's files.
struct ShardFiles {
    shard: Shard,
    csv: PathBuf,
    json: PathBuf,
}

fn fail(path: &Path, message: String) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        message,
    }
}

/// The shard files of `<dir>/<name>.shard-I-of-N.csv`, by (N, I).
fn find_shards(dir: &Path, name: &str) -> Result<Vec<ShardFiles>> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, "cannot list the results folder", e))?;
    let prefix = format!("{name}.shard-");
    let mut out = Vec::new();
    for entry in entries.filter_map(|e| e.ok()) {
        let file = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = file.strip_prefix(&prefix).and_then(|r| r.strip_suffix(".csv")) else {
            continue;
        };
        let Some((i, n)) = rest.split_once("-of-") else {
            continue;
        };
        if let (Ok(index), Ok(count)) = (i.parse(), n.parse()) {
            let shard = Shard { index, count };
            out.push(ShardFiles {
                shard,
                csv: dir.join(&file),
                json: dir.join(format!("{}.json", shard.stem(name))),
            });
        }
    }
    out.sort_by_key(|s| (s.shard.count, s.shard.index));
    Ok(out)
}

/// Merges the shards of `prefix` (`OUT/<name>`, or `OUT/<name>.csv`).
pub fn merge(prefix: &Path) -> Result<MergeReport> {
    let (dir, file) = crate::base::atomic::folder_and_name(prefix);
    let name = file.strip_suffix(".csv").unwrap_or(&file).to_string();
    let shards = find_shards(dir, &name)?;
    let Some(first) = shards.first() else {
        return Err(fail(
            prefix,
            format!("no shard files {name}.shard-I-of-N.csv in {}", dir.display()),
        ));
    };
    let count = first.shard.count;
    if let Some(other) = shards.iter().find(|s| s.shard.count != count) {
        return Err(fail(
            &other.csv,
            format!(
                "shards of different splits in one folder ({} and {}): merge needs the shards of one --shard I/N",
                first.csv.display(),
                other.csv.display()
            ),
        ));
    }
    // Manifests: every shard's, of one plan, written by this isac version.
    let mut manifests: BTreeMap<usize, Finished<'_>> = BTreeMap::new();
    let mut unfinished = Vec::new();
    for s in &shards {
        let Ok(bytes) = std::fs::read(&s.json) else {
            unfinished.push(s.shard.index);
            continue;
        };
        let manifest: Manifest = serde_json::from_slice(&bytes).map_err(|e| {
            fail(
                &s.json,
                format!("is not a manifest of this isac version ({e}): written by another isac version?"),
            )
        })?;
        manifests.insert(
            s.shard.index,
            Finished {
                path: &s.json,
                manifest,
            },
        );
    }
    let (&ref_index, reference) = manifests.iter().next().ok_or_else(|| {
        fail(
            &first.json,
            "no shard has finished (no shard manifest): run the shards first".into(),
        )
    })?;
    let reference = &reference.manifest;
    let plan = reference.plan.clone();
    let ours = env!("CARGO_PKG_VERSION");
    let mut owner: Vec<Vec<usize>> = vec![Vec::new(); plan.units.len()];
    for (&i, f) in &manifests {
        let (path, v) = (f.path, &f.manifest);
        let p = &v.plan;
        if p.isac_version != ours {
            return Err(fail(
                path,
                format!(
                    "written by isac {}, this is isac {ours}: rerun the shards with one version",
                    p.isac_version
                ),
            ));
        }
        if p.fingerprint != plan.fingerprint || p.units != plan.units {
            return Err(fail(
                path,
                format!(
                    "a shard of a different config than shard {ref_index} (config fingerprint {} vs {})",
                    p.fingerprint.get(..12).unwrap_or(&p.fingerprint),
                    plan.fingerprint.get(..12).unwrap_or(&plan.fingerprint)
                ),
            ));
        }
        let Some(claimed) = &v.shard else {
            return Err(fail(path, "is not a shard manifest (no shard)".into()));
        };
        if (claimed.index, claimed.count) != (i, count) {
            return Err(fail(
                path,
                format!(
                    "its manifest says shard {} of {}, its name {i} of {count}: renamed files?",
                    claimed.index, claimed.count
                ),
            ));
        }
        for &u in &claimed.units {
            if let Some(o) = owner.get_mut(u) {
                o.push(i);
            }
        }
    }
    let absent: Vec<usize> = (1..=count)
        .filter(|i| !shards.iter().any(|s| s.shard.index == *i))
        .chain(unfinished.iter().copied())
        .collect();
    let orphans: Vec<String> = (0..plan.units.len())
        .filter(|&u| owner[u].is_empty())
        .map(|u| plan.units[u].label())
        .collect();
    if !absent.is_empty() {
        let names: Vec<String> = absent
            .iter()
            .map(|&index| {
                let stem = Shard { index, count }.stem(&name);
                if unfinished.contains(&index) {
                    format!("{stem} (not finished: no {stem}.json)")
                } else {
                    format!("{stem} (no {stem}.csv)")
                }
            })
            .collect();
        return Err(fail(
            prefix,
            format!(
                "missing shards: {}; their {} points are missing: {}",
                names.join(", "),
                orphans.len(),
                orphans.join(", ")
            ),
        ));
    }
    let repeated: Vec<String> = (0..plan.units.len())
        .filter(|&u| owner[u].len() > 1)
        .map(|u| format!("{} (shards {:?})", plan.units[u].label(), owner[u]))
        .collect();
    if !orphans.is_empty() || !repeated.is_empty() {
        return Err(fail(
            prefix,
            format!(
                "the shards do not cover the sweep once: missing points: [{}]; duplicated points: [{}]",
                orphans.join(", "),
                repeated.join(", ")
            ),
        ));
    }
    let ctx = reference.row_context();
    let mut rows_of: Vec<Vec<PointResult>> = vec![Vec::new(); plan.units.len()];
    for s in &shards {
        let mine: Vec<bool> = owner.iter().map(|o| o.contains(&s.shard.index)).collect();
        let existing = journal::read(&s.csv, &plan, &mine, &ctx)?;
        let missing: Vec<String> = (0..plan.units.len())
            .filter(|&u| mine[u] && !existing.complete[u])
            .map(|u| plan.units[u].label())
            .collect();
        if !missing.is_empty() || !existing.warnings.is_empty() {
            return Err(fail(
                &s.csv,
                format!(
                    "incomplete shard: missing points: {}; rerun it with --shard {}/{count}",
                    missing.join(", "),
                    s.shard.index
                ),
            ));
        }
        for (u, r, _) in existing.rows {
            rows_of[u].push(r);
        }
    }
    let all = vec![true; plan.units.len()];
    let rows = search::assemble(&plan, rows_of, &all, true);
    let csv = run::final_csv(&ctx, &plan, &rows)?;
    let finished = || manifests.values().map(|f| &f.manifest);
    // Predicted points' outlooks and the EKF's lost-track counts live in
    // the shard manifests only (not in the CSV rows).
    let outlooks: HashMap<&str, &manifest::PointRecord> = finished()
        .flat_map(|m| &m.points)
        .map(|p| (p.point_id.as_str(), p))
        .collect();
    let mut points = manifest::points(&rows, &plan);
    for p in &mut points {
        if let Some(shard_point) = outlooks.get(p.point_id.as_str()) {
            p.outlook = shard_point.outlook.clone();
            p.lost_track_rounds = shard_point.lost_track_rounds;
        }
    }
    let merged = Manifest {
        shard: None,
        // Rows read back from the shards have no per-round values: the
        // choices are recomputed, their paired differences are not.
        budget_choices: manifest::budget_choices(&rows, &plan),
        points,
        fits: finished().flat_map(|m| m.fits.iter().cloned()).collect(),
        recording_seconds: finished().map(|m| m.recording_seconds).sum(),
        total_seconds: finished().map(|m| m.total_seconds).sum(),
        reused_rows: finished().map(|m| m.reused_rows).sum(),
        shared_rows: finished().map(|m| m.shared_rows).sum(),
        merged_from: shards.iter().map(|s| s.csv.display().to_string()).collect(),
        ..reference.clone()
    };
    let csv_path = dir.join(format!("{name}.csv"));
    let manifest_path = dir.join(format!("{name}.json"));
    crate::base::files::write_atomic(&csv_path, &csv)?;
    merged.write(&manifest_path)?;
    Ok(MergeReport {
        csv_path,
        manifest_path,
        rows: rows.len(),
        shards: count,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::run::{run, RunOptions};
    use crate::base::progress::Progress;
    use crate::config::parse;
    use crate::experiment::fit::RunEnv;

    const SWEEP: &str = r#"
        name = "m"
        [[sensors]]
        obs_dim = 6
        [simulation]
        train_rounds = 8
        test_rounds = 8
        steps = 10
        [sweep]
        methods = ["uc", "pca"]
        obs_dims = [3, 6]
        comp_dims = [1, 2]
    "#;

    /// The CSV lines of `path` without the `seconds` column (found by its
    /// name: a fixed index went stale when columns were added, and the
    /// test then compared wall times, which differ under load).
    fn rows(path: &Path) -> Vec<String> {
        let text = std::fs::read_to_string(path).unwrap();
        let at = crate::experiment::row::COLUMNS
            .iter()
            .position(|c| *c == "seconds")
            .unwrap();
        text.lines()
            .map(|l| {
                let mut f: Vec<&str> = l.split(',').collect();
                f.remove(at);
                f.join(",")
            })
            .collect()
    }

    #[test]
    fn shards_merge_into_the_unsharded_rows_and_a_missing_shard_is_named() {
        let exp = parse(SWEEP, "m.toml", "m", &[]).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let progress = Progress::silent();
        let env = RunEnv {
            progress: &progress,
            cache: None,
            trained: None,
            rows: None,
        };
        let whole = dir.path().join("whole");
        run(&exp, &whole, env, RunOptions::default()).unwrap();
        let parts = dir.path().join("parts");
        for index in 1..=3 {
            let shard = Some(Shard { index, count: 3 });
            run(
                &exp,
                &parts,
                env,
                RunOptions {
                    shard,
                    fresh: false,
                    rounds: false,
                },
            )
            .unwrap();
        }
        // Shard 2 moved away: merge names it and writes nothing.
        let away = dir.path().join("away.csv");
        std::fs::rename(parts.join("m.shard-2-of-3.csv"), &away).unwrap();
        let e = merge(&parts.join("m")).unwrap_err().to_string();
        assert!(
            e.contains("missing shards: m.shard-2-of-3 (no m.shard-2-of-3.csv)"),
            "{e}"
        );
        assert!(!parts.join("m.csv").exists());
        std::fs::rename(&away, parts.join("m.shard-2-of-3.csv")).unwrap();
        let report = merge(&parts.join("m")).unwrap();
        assert_eq!(report.shards, 3);
        assert_eq!(rows(&report.csv_path), rows(&whole.join("m.csv")));
        let merged = Manifest::read(&report.manifest_path).unwrap();
        assert!(merged.shard.is_none());
        assert_eq!(merged.merged_from.len(), 3);
        assert_eq!(merged.points.len(), report.rows);
    }
}
