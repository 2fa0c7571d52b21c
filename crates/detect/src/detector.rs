//! The on-line detector: one-vs-background FALKON per class with minibootstrap, RLS box
//! refinement per class, inference with per-class NMS, as the public code of
//! hsp-iit/online-detection does them (Maiettini et al. 2019; its Ho3D and demo configurations
//! give the defaults).
//!
//! Training a class needs only that class's images: positives are its boxes (and jittered
//! copies and proposals overlapping them by >= `pos_min_iou`), negatives are proposals with
//! IoU < `neg_max_iou` to every box of the class. Features are normalised as
//! `(f - mean) * 20 / mean_norm` with the statistics of the first class trained, kept for
//! every later class, so that adding or forgetting a class never retrains the others.

use std::path::Path;

use faer::reborrow::ReborrowMut;
use faer::{Mat, MatMut};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use socialteach_learn::falkon::{
    centres_half_positive, Centres, FalkonModel, FalkonParams, FixedCentres, Precision,
};
use socialteach_learn::model_file;
use socialteach_learn::rls::BoxRegressor;
use socialteach_learn::Scalar;
use socialteach_types::params::{positive, ParamError, ParamGuard};
use socialteach_types::{BBox, Detection, Label};

use crate::features::FeatureExtractor;
use crate::proposals::{Proposal, ProposalSource};
use crate::{DetectError, Result, View};

/// The `format` field of a detector model file.
pub const FORMAT_NAME: &str = "socialteach-detector";
/// The version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// Minibootstrap (hard-negative mining over negative batches).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bootstrap {
    /// Negatives per batch.
    pub batch: usize,
    /// Batches.
    pub iterations: usize,
    /// Negatives scoring above this are added to the cache.
    pub hard: f64,
    /// Cached negatives scoring below this are dropped.
    pub easy: f64,
}

impl Default for Bootstrap {
    fn default() -> Self {
        Self {
            batch: 2000,
            iterations: 10,
            hard: -0.7,
            easy: -0.9,
        }
    }
}

/// The detector's parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectorParams {
    /// FALKON Gaussian kernel width, regulariser, centres, CG iterations.
    pub sigma: f64,
    /// FALKON regulariser.
    pub lambda: f64,
    /// FALKON centres.
    pub centres: usize,
    /// FALKON conjugate-gradient iterations.
    pub maxiter: usize,
    /// FALKON working precision (f32 halves kernel time; decisions within ~1e-5).
    pub precision: Precision,
    /// `None`: all negatives in one fit (for comparison).
    pub bootstrap: Option<Bootstrap>,
    /// Proposals overlapping a box at most this much (IoU) are negatives.
    pub neg_max_iou: f64,
    /// Proposals overlapping a box at least this much are positives.
    pub pos_min_iou: f64,
    /// Jittered copies of each box added as positives.
    pub pos_jitter: usize,
    /// Negatives sampled per image (from its proposals).
    pub negatives_per_image: usize,
    /// Proposals overlapping a box at least this much train the box refinement.
    pub reg_min_iou: f64,
    /// Regulariser of the box refinement (RLS).
    pub reg_lambda: f64,
    /// Non-maximum suppression overlap.
    pub nms_iou: f64,
    /// Detections kept per image.
    pub max_detections: usize,
    /// Detections scoring below this are dropped before NMS.
    pub min_score: f64,
    /// Threads of the FALKON fit.
    pub threads: usize,
    /// Seed of the centres and negative sampling.
    pub seed: u64,
}

impl Default for DetectorParams {
    /// The online-detection demo's FALKON settings scaled to the classical features (M 500
    /// instead of 1500), its minibootstrap, box refinement and evaluation settings.
    fn default() -> Self {
        Self {
            sigma: 15.0,
            lambda: 1e-3,
            centres: 500,
            maxiter: 20,
            precision: Precision::F32,
            bootstrap: Some(Bootstrap::default()),
            neg_max_iou: 0.3,
            pos_min_iou: 0.7,
            pos_jitter: 4,
            negatives_per_image: 100,
            reg_min_iou: 0.6,
            reg_lambda: 1000.0,
            nms_iou: 0.3,
            max_detections: 100,
            min_score: -0.5,
            threads: 1,
            seed: 0,
        }
    }
}

impl ParamGuard for DetectorParams {
    /// The detector takes its parameters as they are, once checked.
    type Checked = DetectorParams;

    fn check(&self) -> std::result::Result<DetectorParams, ParamError> {
        for (n, v) in [
            ("sigma", self.sigma),
            ("lambda", self.lambda),
            ("reg_lambda", self.reg_lambda),
        ] {
            positive(n, v)?;
        }
        for (n, v) in [
            ("centres", self.centres),
            ("maxiter", self.maxiter),
            ("max_detections", self.max_detections),
        ] {
            if v == 0 {
                return Err(ParamError::new(n, v, "must be at least 1"));
            }
        }
        if let Some(b) = self.bootstrap {
            if b.batch == 0
                || b.iterations == 0
                || b.easy.is_nan()
                || b.hard.is_nan()
                || b.easy >= b.hard
            {
                return Err(ParamError::new(
                    "bootstrap",
                    format!("{b:?}"),
                    "needs batch, iterations >= 1 and easy < hard",
                ));
            }
        }
        for (n, v) in [
            ("neg_max_iou", self.neg_max_iou),
            ("pos_min_iou", self.pos_min_iou),
            ("reg_min_iou", self.reg_min_iou),
            ("nms_iou", self.nms_iou),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(ParamError::new(n, v, "needs [0, 1]"));
            }
        }
        Ok(self.clone())
    }
}

/// One training image of a class: the view and the class's boxes in it.
#[derive(Clone, Debug)]
pub struct TrainImage<'a> {
    /// The image.
    pub view: View<'a>,
    /// The class's boxes in it.
    pub boxes: Vec<BBox>,
}

/// The features of one class's training set (the expensive, cacheable part).
#[derive(Clone, Debug, Default)]
pub struct ClassData {
    /// Feature length.
    pub dim: usize,
    /// Positive features, row-major.
    pub positives: Vec<f64>,
    /// Negative features, row-major.
    pub negatives: Vec<f64>,
    /// Features of the proposals that train the box refinement.
    pub reg_features: Vec<f64>,
    /// Their targets (box deltas).
    pub reg_targets: Vec<[f64; 4]>,
    /// Images the data came from.
    pub images: usize,
}

impl ClassData {
    /// Appends another image set's samples of the same class.
    pub fn append(&mut self, other: ClassData) {
        if self.dim == 0 {
            self.dim = other.dim;
        }
        self.positives.extend(other.positives);
        self.negatives.extend(other.negatives);
        self.reg_features.extend(other.reg_features);
        self.reg_targets.extend(other.reg_targets);
        self.images += other.images;
    }

    /// Positive features.
    pub fn n_positives(&self) -> usize {
        self.positives.len() / self.dim.max(1)
    }
    /// Negative features.
    pub fn n_negatives(&self) -> usize {
        self.negatives.len() / self.dim.max(1)
    }
}

/// R-CNN box deltas of `g` relative to `p`.
fn deltas(p: &BBox, g: &BBox) -> [f64; 4] {
    let (pw, ph) = (p.width(), p.height());
    let (pcx, pcy) = p.centre();
    let (gcx, gcy) = g.centre();
    [
        (gcx - pcx) / pw,
        (gcy - pcy) / ph,
        (g.width() / pw).ln(),
        (g.height() / ph).ln(),
    ]
}

fn apply_deltas(p: &BBox, d: &[f64]) -> Option<BBox> {
    let (pw, ph) = (p.width(), p.height());
    let (pcx, pcy) = p.centre();
    let clamp = |v: f64| v.clamp(-1.0, 1.0);
    let (cx, cy) = (pcx + clamp(d[0]) * pw, pcy + clamp(d[1]) * ph);
    let (w, h) = (pw * clamp(d[2]).exp(), ph * clamp(d[3]).exp());
    BBox::new(cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0).ok()
}

fn jitter(b: &BBox, rng: &mut impl Rng, min_iou: f64, w: u32, h: u32) -> Option<BBox> {
    for _ in 0..20 {
        let (bw, bh) = (b.width(), b.height());
        let s = 0.12;
        let dx = rng.random_range(-s..s) * bw;
        let dy = rng.random_range(-s..s) * bh;
        let sw = rng.random_range(-s..s).exp();
        let sh = rng.random_range(-s..s).exp();
        let (cx, cy) = b.centre();
        let (nw, nh) = (bw * sw, bh * sh);
        let cand = BBox::new(
            cx + dx - nw / 2.0,
            cy + dy - nh / 2.0,
            cx + dx + nw / 2.0,
            cy + dy + nh / 2.0,
        )
        .ok()?
        .clip(w, h)?;
        if cand.iou(b) >= min_iou {
            return Some(cand);
        }
    }
    None
}

/// Proposals and features for training and detection.
pub struct Runtime<'s> {
    /// The region proposals.
    pub proposals: &'s mut dyn ProposalSource,
    /// The features of the proposals.
    pub features: &'s mut dyn FeatureExtractor,
}

impl std::fmt::Debug for Runtime<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Runtime")
            .field("proposals", &self.proposals.name())
            .field("features", &self.features.name())
            .finish()
    }
}

impl Runtime<'_> {
    /// Proposals and positives / negatives / regression samples of one class's images.
    pub fn prepare(
        &mut self,
        images: &[TrainImage<'_>],
        params: &DetectorParams,
    ) -> Result<ClassData> {
        params.check()?;
        let dim = self.features.dim();
        let mut data = ClassData {
            dim,
            ..ClassData::default()
        };
        let mut rng = rand::rngs::SmallRng::seed_from_u64(params.seed ^ 0x7072_6f70);
        for (i, im) in images.iter().enumerate() {
            let (w, h) = (im.view.rgb.width(), im.view.rgb.height());
            for b in &im.boxes {
                if b.clip(w, h).is_none_or(|c| c.area() < 4.0) {
                    return Err(DetectError::BoxOutside {
                        image: Some(i),
                        bbox: b.to_xywh(),
                        width: w,
                        height: h,
                    });
                }
            }
            let boxes: Vec<BBox> = im.boxes.iter().filter_map(|b| b.clip(w, h)).collect();
            let props: Vec<Proposal> = self.proposals.propose(&im.view)?;
            let best_iou = |p: &BBox| boxes.iter().map(|b| b.iou(p)).fold(0.0, f64::max);
            let mut pos: Vec<BBox> = boxes.clone();
            let mut reg: Vec<(BBox, BBox)> = Vec::new();
            let mut neg: Vec<BBox> = Vec::new();
            for p in &props {
                let iou = best_iou(&p.bbox);
                if iou < params.neg_max_iou {
                    neg.push(p.bbox);
                    continue;
                }
                if iou >= params.pos_min_iou {
                    pos.push(p.bbox);
                }
                if iou >= params.reg_min_iou {
                    if let Some(g) = boxes
                        .iter()
                        .max_by(|a, b| a.iou(&p.bbox).total_cmp(&b.iou(&p.bbox)))
                    {
                        reg.push((p.bbox, *g));
                    }
                }
            }
            for b in &boxes {
                for _ in 0..params.pos_jitter {
                    if let Some(j) = jitter(b, &mut rng, params.pos_min_iou, w, h) {
                        pos.push(j);
                    }
                    if let Some(j) = jitter(b, &mut rng, params.reg_min_iou, w, h) {
                        reg.push((j, *b));
                    }
                }
            }
            neg.shuffle(&mut rng);
            neg.truncate(params.negatives_per_image);
            self.features.extract(&im.view, &pos, &mut data.positives)?;
            self.features.extract(&im.view, &neg, &mut data.negatives)?;
            let rb: Vec<BBox> = reg.iter().map(|r| r.0).collect();
            self.features
                .extract(&im.view, &rb, &mut data.reg_features)?;
            data.reg_targets
                .extend(reg.iter().map(|(p, g)| deltas(p, g)));
        }
        data.images = images.len();
        Ok(data)
    }

    /// Detections of every class in one image.
    pub fn detect(&mut self, model: &OnlineDetector, view: &View<'_>) -> Result<Vec<Detection>> {
        if model.classes.is_empty() {
            return Ok(Vec::new());
        }
        if self.features.name() != model.features || self.features.dim() != model.dim {
            return Err(DetectError::ModelFile(format!(
                "the model was trained on {} features ({} values); this extractor gives {} ({})",
                model.features,
                model.dim,
                self.features.name(),
                self.features.dim()
            )));
        }
        let props = self.proposals.propose(view)?;
        let boxes: Vec<BBox> = props.iter().map(|p| p.bbox).collect();
        let mut feats = Vec::new();
        self.features.extract(view, &boxes, &mut feats)?;
        model.detect_features(&boxes, &feats, view.rgb.width(), view.rgb.height())
    }
}

/// Feature normalisation `(f - mean) * 20 / mean_norm`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normaliser {
    /// Mean feature.
    pub mean: Vec<f64>,
    /// Scale (20 over the mean norm).
    pub scale: f64,
}

impl Normaliser {
    fn fit(rows: &[f64], dim: usize) -> Self {
        let n = rows.len() / dim;
        let mut mean = vec![0.0; dim];
        for r in rows.chunks_exact(dim) {
            for (m, v) in mean.iter_mut().zip(r) {
                *m += v;
            }
        }
        mean.iter_mut().for_each(|m| *m /= n.max(1) as f64);
        let mean_norm = rows
            .chunks_exact(dim)
            .map(|r| {
                r.iter()
                    .zip(&mean)
                    .map(|(v, m)| (v - m).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .sum::<f64>()
            / n.max(1) as f64;
        Self {
            mean,
            scale: if mean_norm > 0.0 {
                20.0 / mean_norm
            } else {
                1.0
            },
        }
    }

    fn apply(&self, rows: &[f64]) -> Mat<f64> {
        let n = rows.len() / self.mean.len().max(1);
        let all: Vec<usize> = (0..n).collect();
        self.apply_rows(rows, &all)
    }

    /// The normalised rows `pick` of the row-major `rows`, as a matrix in `T`.
    fn apply_rows<T: Scalar>(&self, rows: &[f64], pick: &[usize]) -> Mat<T> {
        let mut out = Mat::<T>::zeros(pick.len(), self.mean.len());
        self.apply_into(rows, pick, out.as_mut());
        out
    }

    /// Writes the normalised rows `pick` of `rows` into `out` (`pick.len() x dim`). Rows are
    /// row-major and `out` column-major: blocks of 256 rows are transposed while in cache.
    fn apply_into<T: Scalar>(&self, rows: &[f64], pick: &[usize], mut out: MatMut<'_, T>) {
        let dim = self.mean.len();
        for (b, block) in pick.chunks(256).enumerate() {
            for (j, &m) in self.mean.iter().enumerate() {
                let mut col = out.rb_mut().col_mut(j);
                for (i, &r) in block.iter().enumerate() {
                    col[b * 256 + i] = T::from_f64((rows[r * dim + j] - m) * self.scale);
                }
            }
        }
    }
}

/// How a class was trained.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// The class.
    pub label: String,
    /// Training images.
    pub images: usize,
    /// Positive features.
    pub positives: usize,
    /// Negative features available.
    pub negatives_available: usize,
    /// Negatives the minibootstrap kept.
    pub negatives_used: usize,
    /// FALKON fits.
    pub fits: usize,
    /// Box-refinement samples.
    pub regression_samples: usize,
    /// Training time, seconds.
    pub train_s: f64,
}

/// One learnt class.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassModel {
    /// Its label.
    pub label: Label,
    /// The FALKON classifier.
    pub classifier: FalkonModel,
    /// The box refinement.
    pub regressor: Option<BoxRegressor>,
    /// How it was trained.
    pub report: TrainReport,
}

/// The on-line detector: one FALKON classifier and box refinement per class.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OnlineDetector {
    /// Its parameters.
    pub params: DetectorParams,
    /// Name and length of the features the classes were trained on.
    pub features: String,
    /// Feature length.
    pub dim: usize,
    /// Feature normalisation (from the first class's data).
    pub normaliser: Option<Normaliser>,
    /// The classes.
    pub classes: Vec<ClassModel>,
}

#[derive(Serialize, Deserialize)]
struct Envelope {
    format: String,
    version: u32,
    #[serde(flatten)]
    model: OnlineDetector,
}

impl OnlineDetector {
    /// A detector knowing no class, for `features`.
    pub fn new(params: DetectorParams, features: &dyn FeatureExtractor) -> Result<Self> {
        params.check()?;
        Ok(Self {
            params,
            features: features.name().into(),
            dim: features.dim(),
            normaliser: None,
            classes: Vec::new(),
        })
    }

    /// The classes' labels.
    pub fn labels(&self) -> Vec<&str> {
        self.classes.iter().map(|c| c.label.as_str()).collect()
    }

    /// Trains (or retrains) class `label` from its data; the other classes are untouched.
    pub fn add_class(&mut self, label: &Label, data: &ClassData) -> Result<TrainReport> {
        let start = std::time::Instant::now();
        if data.dim != self.dim {
            return Err(DetectError::FeatureLength {
                what: format!("class {label}'s data"),
                got: data.dim,
                expected: self.dim,
            });
        }
        let (np, nn) = (data.n_positives(), data.n_negatives());
        if np == 0 {
            return Err(DetectError::NoSamples {
                label: label.to_string(),
                what: "positive samples (no boxes)",
                images: data.images,
            });
        }
        if nn == 0 {
            return Err(DetectError::NoSamples {
                label: label.to_string(),
                what: "negative proposals",
                images: data.images,
            });
        }
        // The first class's data fixes the normalisation for every later one.
        let norm = match &self.normaliser {
            Some(n) => n.clone(),
            None => {
                let mut all = data.positives.clone();
                all.extend_from_slice(&data.negatives);
                let n = Normaliser::fit(&all, self.dim);
                self.normaliser = Some(n.clone());
                n
            }
        };
        let pos = norm.apply(&data.positives);
        // Negatives stay raw: the minibootstrap normalises only the batches it scores.
        let neg_all = &data.negatives;
        let mut order: Vec<usize> = (0..nn).collect();
        let mut rng = rand::rngs::SmallRng::seed_from_u64(self.params.seed);
        order.shuffle(&mut rng);
        let p = &self.params;
        let mut fits = 0;
        let (classifier, used) = match p.bootstrap {
            Some(b) => {
                let (model, used, n_fits) = match p.precision {
                    Precision::F32 => self.bootstrap::<f32>(&norm, &pos, neg_all, &order, b)?,
                    Precision::F64 => self.bootstrap::<f64>(&norm, &pos, neg_all, &order, b)?,
                };
                fits += n_fits;
                (model, used)
            }
            None => {
                fits += 1;
                (self.fit_falkon(&norm, &pos, neg_all, &order)?, nn)
            }
        };
        let n_reg = data.reg_targets.len();
        let regressor = if n_reg >= 10 {
            let x = norm.apply(&data.reg_features);
            let t = Mat::from_fn(n_reg, 4, |i, j| data.reg_targets[i][j]);
            Some(BoxRegressor::fit(x.as_ref(), t.as_ref(), p.reg_lambda)?)
        } else {
            None
        };
        let report = TrainReport {
            label: label.as_str().into(),
            images: data.images,
            positives: np,
            negatives_available: nn,
            negatives_used: used,
            fits,
            regression_samples: n_reg,
            train_s: start.elapsed().as_secs_f64(),
        };
        let model = ClassModel {
            label: label.clone(),
            classifier,
            regressor,
            report: report.clone(),
        };
        match self.classes.iter_mut().find(|c| c.label == *label) {
            Some(c) => *c = model,
            None => self.classes.push(model),
        }
        Ok(report)
    }

    /// Minibootstrap with the centres fixed after the first batch (at most half positives, the
    /// rest from negative batch 0): the preconditioner is factorised once, every sample's
    /// kernel row is computed once (when its batch is scored) and kept while it is cached, and
    /// each refit warm-starts CG from the previous solution.
    fn bootstrap<T: Scalar>(
        &self,
        norm: &Normaliser,
        pos: &Mat<f64>,
        neg: &[f64],
        order: &[usize],
        b: Bootstrap,
    ) -> Result<(FalkonModel, usize, usize)> {
        let p = &self.params;
        let (np, d) = (pos.nrows(), pos.ncols());
        let batches: Vec<&[usize]> = order.chunks(b.batch).take(b.iterations).collect();
        let first = batches.first().copied().unwrap_or(&[]);
        let pos_t = Mat::<T>::from_fn(np, d, |i, j| T::from_f64(pos[(i, j)]));
        let neg_t = |rows: &[usize]| norm.apply_rows::<T>(neg, rows);
        // Centres: indices into [positives; batch 0].
        let y0: Vec<bool> = (0..np + first.len()).map(|i| i < np).collect();
        let cidx = centres_half_positive(&y0, p.centres, p.seed);
        let first_t = neg_t(first);
        let centres = Mat::<T>::from_fn(cidx.len(), d, |i, j| {
            let k = cidx[i];
            if k < np {
                pos_t[(k, j)]
            } else {
                first_t[(k - np, j)]
            }
        });
        let params = FalkonParams {
            sigma: p.sigma,
            lambda: p.lambda,
            // Not used by FixedCentres (the centres are passed as rows); any valid value.
            centres: Centres::Uniform { m: 1, seed: 0 },
            maxiter: p.maxiter,
            precision: p.precision,
            threads: p.threads.max(1),
            ..FalkonParams::default()
        }
        .check()?;
        let fc = FixedCentres::<T>::new(&params, centres.as_ref())?;
        let k_pos = fc.kernel_rows(pos_t.as_ref());
        let m = centres.nrows();
        let mut cache_idx: Vec<usize> = first.to_vec();
        let mut cache_rows = fc.kernel_rows(first_t.as_ref());
        // Intermediate refits only steer which negatives are hard: warm-started, a quarter of
        // the CG iterations; the final cache gets the full count.
        let solve =
            |rows: &Mat<T>, warm: Option<&Mat<T>>, maxiter: usize| -> Result<(Mat<T>, usize)> {
                let n = np + rows.nrows();
                // Two block copies (column by column), not one closure call per value.
                let mut knm = Mat::<T>::zeros(n, m);
                knm.as_mut().subrows_mut(0, np).copy_from(&k_pos);
                knm.as_mut().subrows_mut(np, rows.nrows()).copy_from(rows);
                let y = Mat::<T>::from_fn(n, 1, |i, _| if i < np { T::one() } else { -T::one() });
                Ok(fc.solve(knm.as_ref(), y.as_ref(), warm, maxiter, 1e-7)?)
            };
        let quick = (p.maxiter / 4).max(3);
        let last = batches.len().saturating_sub(1);
        let budget = |k: usize| if k == last { p.maxiter } else { quick };
        let (mut beta, mut iterations) = solve(&cache_rows, None, budget(0))?;
        let mut fits = 1;
        for (k, batch) in batches.iter().enumerate().skip(1) {
            let rows_b = fc.kernel_rows(neg_t(batch).as_ref());
            let sb = fc.decision_from_rows(rows_b.as_ref(), &beta);
            let sc = fc.decision_from_rows(cache_rows.as_ref(), &beta);
            let keep: Vec<usize> = (0..cache_idx.len()).filter(|&i| sc[i] >= b.easy).collect();
            let hard: Vec<usize> = (0..batch.len()).filter(|&i| sb[i] > b.hard).collect();
            let (next_idx, next_rows) = if keep.is_empty() && hard.is_empty() {
                (batch.to_vec(), rows_b)
            } else {
                let n = keep.len() + hard.len();
                let mut rows = Mat::<T>::zeros(n, m);
                for j in 0..m {
                    let (c, b) = (cache_rows.col(j), rows_b.col(j));
                    let mut o = rows.as_mut().col_mut(j);
                    for (i, &r) in keep.iter().enumerate() {
                        o[i] = c[r];
                    }
                    for (i, &r) in hard.iter().enumerate() {
                        o[keep.len() + i] = b[r];
                    }
                }
                let idx = keep
                    .iter()
                    .map(|&i| cache_idx[i])
                    .chain(hard.iter().map(|&i| batch[i]))
                    .collect();
                (idx, rows)
            };
            cache_idx = next_idx;
            cache_rows = next_rows;
            let (nb, it) = solve(&cache_rows, Some(&beta), budget(k))?;
            beta = nb;
            iterations += it;
            fits += 1;
        }
        Ok((
            fc.model(&beta, p.precision, iterations),
            cache_idx.len(),
            fits,
        ))
    }

    fn fit_falkon(
        &self,
        norm: &Normaliser,
        pos: &Mat<f64>,
        neg: &[f64],
        neg_idx: &[usize],
    ) -> Result<FalkonModel> {
        let (np, d) = (pos.nrows(), pos.ncols());
        let n = np + neg_idx.len();
        let mut x = Mat::<f64>::zeros(n, d);
        x.as_mut().subrows_mut(0, np).copy_from(pos);
        norm.apply_into(neg, neg_idx, x.as_mut().subrows_mut(np, neg_idx.len()));
        let y: Vec<bool> = (0..n).map(|i| i < np).collect();
        let t = Mat::from_fn(n, 1, |i, _| if y[i] { 1.0 } else { -1.0 });
        let params = FalkonParams {
            sigma: self.params.sigma,
            lambda: self.params.lambda,
            centres: Centres::Given {
                indices: centres_half_positive(&y, self.params.centres, self.params.seed),
            },
            maxiter: self.params.maxiter,
            precision: self.params.precision,
            threads: self.params.threads.max(1),
            ..FalkonParams::default()
        };
        Ok(params.check()?.fit(x.as_ref(), t.as_ref())?)
    }

    /// Removes class `label`.
    pub fn forget(&mut self, label: &str) -> Result<()> {
        let before = self.classes.len();
        self.classes.retain(|c| c.label.as_str() != label);
        if self.classes.len() == before {
            return Err(DetectError::UnknownClass {
                label: label.into(),
                known: self.labels().into_iter().map(String::from).collect(),
            });
        }
        Ok(())
    }

    /// Detections from proposals and their (raw) features in a `w` x `h` image.
    pub fn detect_features(
        &self,
        boxes: &[BBox],
        feats: &[f64],
        w: u32,
        h: u32,
    ) -> Result<Vec<Detection>> {
        if boxes.is_empty() || self.classes.is_empty() {
            return Ok(Vec::new());
        }
        if feats.len() != boxes.len() * self.dim {
            return Err(DetectError::FeatureLength {
                what: format!("the features of {} boxes", boxes.len()),
                got: feats.len(),
                expected: boxes.len() * self.dim,
            });
        }
        let Some(norm) = &self.normaliser else {
            return Ok(Vec::new());
        };
        let x = norm.apply(feats);
        // Classes are independent: score them on up to `threads` workers.
        let per_class = |c: &ClassModel| -> Result<Vec<Detection>> {
            let mut out = Vec::new();
            self.class_detections(c, &x, boxes, w, h, &mut out)?;
            Ok(out)
        };
        let threads = self.params.threads.max(1).min(self.classes.len());
        let mut out = Vec::new();
        if threads <= 1 {
            for c in &self.classes {
                out.extend(per_class(c)?);
            }
        } else {
            let chunk = self.classes.len().div_ceil(threads);
            let parts: Vec<Result<Vec<Detection>>> = std::thread::scope(|s| {
                let hs: Vec<_> = self
                    .classes
                    .chunks(chunk)
                    .map(|cs| {
                        s.spawn(move || -> Result<Vec<Detection>> {
                            let mut v = Vec::new();
                            for c in cs {
                                v.extend(per_class(c)?);
                            }
                            Ok(v)
                        })
                    })
                    .collect();
                hs.into_iter()
                    .map(|h| {
                        h.join()
                            .unwrap_or_else(|_| Err(DetectError::Thread("scoring")))
                    })
                    .collect()
            });
            for p in parts {
                out.extend(p?);
            }
        }
        out.sort_by(|a, b| b.score.total_cmp(&a.score));
        out.truncate(self.params.max_detections);
        Ok(out)
    }

    fn class_detections(
        &self,
        c: &ClassModel,
        x: &Mat<f64>,
        boxes: &[BBox],
        w: u32,
        h: u32,
        out: &mut Vec<Detection>,
    ) -> Result<()> {
        let scores = c.classifier.decision_function(x.as_ref())?;
        let keep: Vec<usize> = (0..boxes.len())
            .filter(|&i| scores[i] >= self.params.min_score)
            .collect();
        if keep.is_empty() {
            return Ok(());
        }
        let refined: Vec<BBox> = match &c.regressor {
            Some(r) => {
                let xk = rows_of(x, &keep);
                let d = r.predict(xk.as_ref())?;
                keep.iter()
                    .enumerate()
                    .map(|(k, &i)| {
                        let dd = [d[(k, 0)], d[(k, 1)], d[(k, 2)], d[(k, 3)]];
                        apply_deltas(&boxes[i], &dd)
                            .and_then(|b| b.clip(w, h))
                            .unwrap_or(boxes[i])
                    })
                    .collect()
            }
            None => keep.iter().map(|&i| boxes[i]).collect(),
        };
        let mut cands: Vec<Proposal> = keep
            .iter()
            .zip(&refined)
            .map(|(&i, b)| Proposal {
                bbox: *b,
                score: scores[i],
            })
            .collect();
        cands.sort_by(|a, b| b.score.total_cmp(&a.score));
        let mut kept: Vec<Proposal> = Vec::new();
        for cand in cands {
            if kept.len() >= self.params.max_detections {
                break;
            }
            if kept
                .iter()
                .all(|k| k.bbox.iou(&cand.bbox) <= self.params.nms_iou)
            {
                kept.push(cand);
            }
        }
        out.extend(kept.into_iter().map(|p| Detection {
            bbox: p.bbox,
            label: c.label.clone(),
            score: p.score,
        }));
        Ok(())
    }

    /// The model as a versioned JSON file's text.
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string(&Envelope {
            format: FORMAT_NAME.into(),
            version: FORMAT_VERSION,
            model: self.clone(),
        })
        .map_err(|e| DetectError::ModelFile(e.to_string()))
    }

    /// A model from a file's text, checking format and version.
    pub fn from_json(text: &str) -> Result<Self> {
        model_file::check_header(text, "detector model", FORMAT_NAME, FORMAT_VERSION)
            .map_err(DetectError::ModelFile)?;
        let env: Envelope =
            serde_json::from_str(text).map_err(|e| DetectError::ModelFile(e.to_string()))?;
        Ok(env.model)
    }

    /// Reads a model file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| DetectError::ModelIo {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&text).map_err(|e| DetectError::InFile {
            path: path.to_path_buf(),
            source: Box::new(e),
        })
    }

    /// Writes the model atomically (temporary file, fsync, rename).
    pub fn save(&self, path: &Path) -> Result<()> {
        socialteach_types::fs::write_atomic(path, self.to_json()?.as_bytes()).map_err(|source| {
            DetectError::ModelIo {
                path: path.to_path_buf(),
                source,
            }
        })
    }
}

fn rows_of(x: &Mat<f64>, idx: &[usize]) -> Mat<f64> {
    Mat::from_fn(idx.len(), x.ncols(), |i, j| x[(idx[i], j)])
}
