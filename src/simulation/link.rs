//! One sensor as a point uses it (its rows of C, noise, compressor and
//! quantiser), and the stacked measurement model the fusion centre's filter
//! runs on a point's links.

use nalgebra::DMatrix;

use crate::compress::quantizer::Quantizer;
use crate::compress::Compressor;
use crate::model::array::ArraySensor;
use crate::model::channel::LinkChannel;
use crate::model::kalman::{FilterModel, MeasurementModel};

/// One sensor as a point uses it.
pub struct Link<'a> {
    /// Index of the sensor in the config: selects its noise streams.
    pub sensor_index: usize,
    /// The first `obs_dim` rows of C^s.
    pub c: DMatrix<f64>,
    /// Standard deviation of each noise component, sqrt(r_s).
    pub noise_std: f64,
    /// Normals drawn per step for this sensor (its full row count, so that
    /// noise is nested across observation dims); only the first `obs_dim` are used.
    pub drawn_rows: usize,
    /// The compressor applied to this sensor's observations.
    pub compressor: &'a dyn Compressor,
    /// The quantiser of what it transmits (`None`: real numbers).
    pub quantizer: Option<&'a Quantizer>,
    /// An array node: y = h(position) + w (`c` is then h's Jacobian at the
    /// target, unused by the loop); `None`: y = C x + w.
    pub array: Option<ArraySensor>,
    /// The channel its packets cross (ideal: every packet at once).
    pub channel: LinkChannel,
}

impl Link<'_> {
    /// Rows of this link's observation.
    pub fn obs_dim(&self) -> usize {
        self.c.nrows()
    }

    /// True when the fusion centre receives y itself (UC on an unquantised
    /// link): no compression step, no reconstruction error.
    pub fn sends_y(&self) -> bool {
        self.compressor.is_identity() && self.quantizer.is_none()
    }
}

/// The stacked measurement model the filter uses for these links.
///
/// Nominal: the stacked C and the block-diagonal R, whatever the
/// compressors. Distortion-aware: a linear compressor's rows are
/// processed as z = E y^ (projection E, so H = E C and R_z = E R E'); a
/// nonlinear one's noise block is R + its measured reconstruction-error
/// covariance; a quantised link adds its quantisation noise step^2/12
/// to each processed component (of z, or of y for UC).
pub fn measurement_model(
    links: &[Link<'_>],
    noise_var: impl Fn(usize) -> f64,
    filter: FilterModel,
) -> MeasurementModel {
    let m: usize = links.iter().map(|l| l.obs_dim()).sum();
    let nx = links.first().map_or(0, |l| l.c.ncols());
    let aware = filter == FilterModel::DistortionAware;
    let mut c = DMatrix::<f64>::zeros(m, nx);
    let mut r = DMatrix::<f64>::zeros(m, m);
    let mut encoders: Vec<Option<DMatrix<f64>>> = Vec::new();
    let mut added: Vec<f64> = Vec::new();
    let mut row = 0;
    for l in links {
        let o = l.obs_dim();
        c.rows_mut(row, o).copy_from(&l.c);
        let mut block = DMatrix::<f64>::identity(o, o) * noise_var(l.sensor_index);
        let mut encoder = None;
        if aware && !l.compressor.is_identity() {
            match (l.compressor.linear(), l.compressor.residual_covariance()) {
                (Some(map), _) => encoder = Some(map.encoder),
                (None, Some(cov)) => block += cov,
                (None, None) => {}
            }
        }
        let processed = encoder.as_ref().map_or(o, |e| e.nrows());
        match l.quantizer.filter(|_| aware) {
            Some(q) => added.extend(q.noise_variance().iter()),
            None => added.extend(std::iter::repeat_n(0.0, processed)),
        }
        r.view_mut((row, row), (o, o)).copy_from(&block);
        encoders.push(encoder);
        row += o;
    }
    let project = encoders.iter().any(Option::is_some).then(|| {
        let rows: usize = links
            .iter()
            .zip(&encoders)
            .map(|(l, e)| e.as_ref().map_or(l.obs_dim(), |e| e.nrows()))
            .sum();
        let mut t = DMatrix::<f64>::zeros(rows, m);
        let (mut at, mut col) = (0, 0);
        for (l, e) in links.iter().zip(&encoders) {
            let o = l.obs_dim();
            let block = e.clone().unwrap_or_else(|| DMatrix::identity(o, o));
            t.view_mut((at, col), (block.nrows(), o)).copy_from(&block);
            at += block.nrows();
            col += o;
        }
        t
    });
    let added = added
        .iter()
        .any(|&a| a != 0.0)
        .then(|| nalgebra::DVector::from_vec(added));
    MeasurementModel { c, r, project, added }
}

/// The rows each link contributes to what the filter processes under
/// `filter` (its k latent rows when a distortion-aware filter processes a
/// linear compressor's z, its o rows otherwise), in the order of
/// [`measurement_model`]'s processed model.
pub fn processed_rows(links: &[Link<'_>], filter: FilterModel) -> Vec<usize> {
    let aware = filter == FilterModel::DistortionAware;
    links
        .iter()
        .map(|l| match l.compressor.linear() {
            Some(map) if aware && !l.compressor.is_identity() => map.encoder.nrows(),
            _ => l.obs_dim(),
        })
        .collect()
}

/// One link's part of the processed model: what the filter processes of
/// it is z_s = T_s y_s (T_s = I when the filter processes y itself) with
/// z_s = H_s x + noise of covariance R_s.
#[derive(Clone, Debug)]
pub struct LinkBlock {
    /// H_s (`m_s x N_x`).
    pub h: DMatrix<f64>,
    /// R_s (`m_s x m_s`).
    pub r: DMatrix<f64>,
    /// T_s (`m_s x o_s`); `None`: the identity.
    pub project: Option<DMatrix<f64>>,
}

/// Every link's [`LinkBlock`] of [`measurement_model`]'s processed model
/// under `filter` (its blocks are the links', the noise block-diagonal).
pub fn link_blocks(links: &[Link<'_>], noise_var: impl Fn(usize) -> f64, filter: FilterModel) -> Vec<LinkBlock> {
    let model = measurement_model(links, noise_var, filter);
    let (h, r) = model.processed();
    let rows = processed_rows(links, filter);
    let (mut at, mut col) = (0, 0);
    let mut out = Vec::new();
    for (l, m) in links.iter().zip(rows) {
        let o = l.obs_dim();
        out.push(LinkBlock {
            h: h.rows(at, m).into_owned(),
            r: r.view((at, at), (m, m)).into_owned(),
            project: model.project.as_ref().map(|t| t.view((at, col), (m, o)).into_owned()),
        });
        at += m;
        col += o;
    }
    out
}
