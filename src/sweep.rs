//! Sweep expansion: an [`Experiment`] becomes the list of points it evaluates.
//!
//! A point is (method, mode, obs dim per sensor, comp dim per sensor). Each
//! `[sweep]` contributes the product of its lists; `uc` contributes one
//! online point per obs dim (its comp dim is its obs dim). Points repeated
//! across sweeps are evaluated once, at their first position.

use crate::closed_loop::Mode;
use crate::compress::Method;
use crate::config::Experiment;

/// One evaluated configuration.
#[derive(Clone, Debug, PartialEq, Eq, Hash, serde::Serialize)]
pub struct Point {
    /// Compression method.
    pub method: Method,
    /// Online or offline.
    pub mode: Mode,
    /// Observation dim of each sensor.
    pub obs_dims: Vec<usize>,
    /// Compression dim of each sensor.
    pub comp_dims: Vec<usize>,
}

impl Point {
    /// Total transmitted dimension sum_s dim(z^s) (Sec. III-A).
    pub fn budget(&self) -> usize {
        self.comp_dims.iter().sum()
    }

    /// A short human-readable label, e.g. `pca online obs=20 comp=4`.
    pub fn label(&self) -> String {
        format!(
            "{} {} obs={} comp={}",
            self.method.name(),
            self.mode.name(),
            join(&self.obs_dims),
            join(&self.comp_dims)
        )
    }
}

/// Per-sensor values joined with `;`, the CSV convention.
pub fn join<T: ToString>(v: &[T]) -> String {
    v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(";")
}

/// Expands every sweep of `exp` into points, in config order, without repeats.
pub fn points(exp: &Experiment) -> Vec<Point> {
    let mut out: Vec<Point> = Vec::new();
    let mut push = |p: Point| {
        if !out.contains(&p) {
            out.push(p);
        }
    };
    for sw in &exp.sweeps {
        for &method in &sw.methods {
            if method == Method::Uc {
                for obs in &sw.obs_dims {
                    push(Point {
                        method,
                        mode: Mode::Online,
                        obs_dims: obs.clone(),
                        comp_dims: obs.clone(),
                    });
                }
                continue;
            }
            for &mode in &sw.modes {
                for obs in &sw.obs_dims {
                    for &k in &sw.comp_dims {
                        push(Point {
                            method,
                            mode,
                            obs_dims: obs.clone(),
                            comp_dims: vec![k; obs.len()],
                        });
                    }
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::parse;

    #[test]
    fn expands_products_and_uc_once_per_obs_dim() {
        let text = r#"
            [[sensors]]
            obs_dim = 20
            [[sweep]]
            methods = ["uc"]
            obs_dims = [1, 2, 20]
            [[sweep]]
            methods = ["pca", "uc"]
            modes = ["online", "offline"]
            obs_dims = [20]
            comp_dims = [1, 2]
        "#;
        let exp = parse(text, "t.toml", "t", &[]).unwrap();
        let pts = points(&exp);
        let labels: Vec<String> = pts.iter().map(|p| p.label()).collect();
        assert_eq!(
            labels,
            [
                "uc online obs=1 comp=1",
                "uc online obs=2 comp=2",
                "uc online obs=20 comp=20",
                "pca online obs=20 comp=1",
                "pca online obs=20 comp=2",
                "pca offline obs=20 comp=1",
                "pca offline obs=20 comp=2",
            ]
        );
        assert_eq!(pts[4].budget(), 2);
    }
}
