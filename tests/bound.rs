//! `isac bound`: the rate-cost curve end to end, read back as a researcher
//! would (CSV columns, manifest), and its bad input.

use isac::experiment::bound::{BoundManifest, BoundRow};

use crate::util::*;

#[test]
fn bound_writes_a_monotone_curve_per_obs_dims_and_a_manifest() {
    let d = Dir::new();
    d.create("small.toml", SMALL);
    let out = d.isac(&["bound", "small.toml", "--out", "out", "--levels", "9"]).ok();
    // SMALL sweeps obs dims 2 and 8: 2 rows leave a singular innovation, so only 8 has a curve.
    assert!(out.stdout.contains("skipped obs_dims 2"), "{out}");
    let text = d.read("out/small_bound.csv");
    assert_eq!(text.lines().next(), Some("experiment,obs_dims,lqr_cost,bits_per_step"));
    let rows: Vec<BoundRow> = csv::Reader::from_reader(text.as_bytes())
        .deserialize()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(rows.len(), 9, "{text}");
    assert!(rows.iter().all(|r| r.obs_dims == "8" && r.experiment == "small"));
    for pair in rows.windows(2) {
        assert!(
            pair[1].lqr_cost > pair[0].lqr_cost && pair[1].bits_per_step < pair[0].bits_per_step,
            "{text}"
        );
    }
    let m: BoundManifest = serde_json::from_str(&d.read("out/small_bound.json")).unwrap();
    assert_eq!(m.provenance.format, isac::experiment::bound::FORMAT);
    assert_eq!(m.curves.len(), 1);
    let curve = &m.curves[0];
    // The grid spans J_LQG (1 + 1e-3) to 3 J_LQG.
    let (first, last) = (rows[0].lqr_cost / curve.j_lqg, rows[8].lqr_cost / curve.j_lqg);
    assert!(
        (first - 1.001).abs() < 1e-12 && (last - 3.0).abs() < 1e-12,
        "{first} {last}"
    );
    // Milestones are points of the same function: between the neighbouring grid rows.
    let at_5 = curve.milestones.iter().find(|ms| ms.cost_ratio == 1.05).unwrap();
    let above = rows.iter().rfind(|r| r.lqr_cost < at_5.lqr_cost).unwrap();
    assert!(at_5.bits_per_step < above.bits_per_step, "{at_5:?} {above:?}");
    assert_eq!(m.skipped.len(), 1);
    // Same config, same curve.
    d.isac(&["bound", "small.toml", "--out", "again", "--levels", "9"]).ok();
    assert_eq!(d.read("again/small_bound.csv"), text);
}

#[test]
fn bound_bad_input_is_one_line_exit_2_and_damages_nothing() {
    let d = Dir::new();
    d.create("out/small_bound.csv", "precious");
    d.create("small.toml", SMALL);
    let few = edit(SMALL, "obs_dims = [2, 8]", "obs_dims = [2]");
    let few = edit(
        &few,
        "obs_dims = [8]\ncomp_dims = [2, 4]",
        "obs_dims = [3]\ncomp_dims = [2]",
    );
    d.create("few.toml", &few);
    for (args, needle) in [
        (vec!["bound", "small.toml", "--levels", "1"], "--levels: levels: 1"),
        (
            vec!["bound", "few.toml"],
            "few.toml: sweep.obs_dims: no observation dimensions with a bound",
        ),
        (vec!["bound", "missing.toml"], "missing.toml"),
    ] {
        let mut full = args.clone();
        full.extend(["--out", "out"]);
        let out = d.isac(&full).exits(2);
        assert_eq!(out.stderr.trim_end().lines().count(), 1, "{out}");
        assert!(out.stderr.contains(needle), "`{needle}` not in {out}");
        assert_eq!(d.read("out/small_bound.csv"), "precious");
    }
}

#[test]
fn committed_bounds_are_what_isac_bound_computes() {
    // Every curve in results/bound/ is recomputed from its config and levels.
    // The committed curves were solved over another BLAS and LAPACK (one
    // that picks its kernels by CPU) than src/bound/lapack.rs, and a last-bit
    // difference moves the interior-point iterates and so where within its
    // tolerance Clarabel stops: the budget levels (lqr_cost) must agree to
    // 1e-6 relative, the rates to 1e-6 relative or 1e-5 bits (the largest
    // difference measured is 3.6e-6 bits, table1's curves; across CPUs
    // 2.55e-6 bits: results/logs/reproducibility/bound-curves-epyc-fam23.log).
    let root = Dir::repo();
    let out = Dir::new();
    let manifests: Vec<_> = root
        .list("results/bound")
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    assert!(!manifests.is_empty(), "no committed bounds");
    for path in manifests {
        let m: BoundManifest = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let name = &m.provenance.config.name;
        let committed: Vec<BoundRow> = csv::Reader::from_path(root.join(format!("results/bound/{name}_bound.csv")))
            .unwrap()
            .deserialize()
            .collect::<Result<_, _>>()
            .unwrap();
        let levels = committed.len() / m.curves.len();
        root.isac(&[
            "bound",
            &m.provenance.config_file,
            "--out",
            out.path().to_str().unwrap(),
            "--levels",
        ])
        .arg(levels.to_string())
        .ok();
        let fresh: Vec<BoundRow> = csv::Reader::from_path(out.join(format!("{name}_bound.csv")))
            .unwrap()
            .deserialize()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(fresh.len(), committed.len(), "{name}");
        for (f, c) in fresh.iter().zip(&committed) {
            assert_eq!((&f.experiment, &f.obs_dims), (&c.experiment, &c.obs_dims), "{name}");
            assert!(
                (f.lqr_cost - c.lqr_cost).abs() <= 1e-6 * c.lqr_cost.abs(),
                "{name}: {f:?} vs committed {c:?}"
            );
            let bits = (f.bits_per_step - c.bits_per_step).abs();
            assert!(
                bits <= 1e-6 * c.bits_per_step.abs() || bits <= 1e-5,
                "{name}: {f:?} vs committed {c:?}"
            );
        }
    }
}
