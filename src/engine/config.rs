//! The pipeline file: TOML schema (DESIGN.md), loading and `--set` overrides; the range
//! checks are in `validate`.
//!
//! Validation happens once, at the edge (`parse`): everything downstream receives parameters
//! that are known to be in range. Errors name the file, the line (when the TOML parser knows
//! it) and the key.
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// A pipeline error: where (file or `--set`) and what.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{origin}: {message}")]
pub struct ConfigError {
    pub origin: String,
    pub message: String,
}

pub(super) fn err(origin: &str, message: impl Into<String>) -> ConfigError {
    ConfigError {
        origin: origin.to_string(),
        message: message.into(),
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pipeline {
    pub name: String,
    pub dataset: DatasetCfg,
    #[serde(default)]
    pub mesh: MeshCfg,
    #[serde(default)]
    pub cloud: CloudCfg,
    #[serde(default)]
    pub laplacian: LaplacianCfg,
    #[serde(default)]
    pub eigen: EigenCfg,
    #[serde(default)]
    pub descriptors: DescriptorsCfg,
    #[serde(default)]
    pub pooling: PoolingCfg,
    #[serde(default)]
    pub learn: LearnCfg,
    #[serde(default)]
    pub eval: EvalCfg,
    #[serde(default)]
    pub cache: CacheCfg,
}

/// What the per-shape chain persists of the point descriptors (`cache.point_descriptors`).
/// They only feed pooling and are cheap to recompute from the eigenpairs, so by default they
/// are not stored: pooling always uses the values just computed in f64 (or a stored f64
/// artifact, which holds the same bits), whatever is chosen here, so no metric depends on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PointStore {
    /// Not persisted (computed in memory when a pooled artifact is made).
    #[default]
    None,
    /// Persisted rounded to f32 (half the bytes), for inspection; never read back by a build.
    F32,
    /// Persisted as computed (what csd did before this setting).
    F64,
}

/// The `[cache]` section: what is persisted besides what the build needs.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CacheCfg {
    pub point_descriptors: PointStore,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetCfg {
    /// Folder of .obj/.off/.ply/.stl files (relative to the pipeline file).
    pub meshes: Option<PathBuf>,
    /// PSB .cla file; model id = file stem as an integer.
    pub labels: Option<PathBuf>,
    /// Alternative to `labels`: the first capture group of the file stem is the class.
    pub label_regex: Option<String>,
    /// One global factor applied to all vertex coordinates, or "auto" (derived from the
    /// dataset's spectra, see [`ScaleCfg`]).
    #[serde(default)]
    pub scale: ScaleCfg,
    /// Write the built-in procedural dataset into `meshes` (and `labels`) before building.
    pub generate: Option<GenerateCfg>,
    /// Alternative start: precomputed pooled descriptors per kind, CSV files without header,
    /// one row per shape in model-id order of the `.cla` (see `engine::import`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub descriptors: Option<BTreeMap<Descriptor, PathBuf>>,
}

/// Parameters of the built-in procedural dataset (see `procedural::demo`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerateCfg {
    pub classes: usize,
    pub per_class: usize,
    #[serde(default = "default_resolution")]
    pub resolution: usize,
    #[serde(default)]
    pub seed: u64,
    /// Near-twin classes' largest relative difference in body proportions.
    #[serde(default = "default_twin_spread")]
    pub twin_spread: f64,
    /// `humanoid` (default) or `blob` (cheap bumped spheres for scale tests).
    #[serde(default)]
    pub kind: crate::procedural::demo::DemoKind,
}

fn default_twin_spread() -> f64 {
    crate::procedural::demo::TWIN_SPREAD
}

/// `dataset.scale`: the one global shape constant of PAPER.md §1.
///
/// `Auto` (the default) picks one factor for the whole dataset so that the siHKS time window
/// covers its spectra: s = √(median λ₁ · α^((τ₀+τ₁)/2)), λ₁ the first non-zero eigenvalue of
/// each shape in file units and α^τ the siHKS times, so that the median shape's e^{−λ₁t}
/// decays at the centre of the window (see `engine::queries::auto_scale`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ScaleCfg {
    #[default]
    Auto,
    Factor(f64),
}

impl fmt::Display for ScaleCfg {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScaleCfg::Auto => f.write_str("auto"),
            ScaleCfg::Factor(v) => write!(f, "{v}"),
        }
    }
}

impl Serialize for ScaleCfg {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            ScaleCfg::Auto => s.serialize_str("auto"),
            ScaleCfg::Factor(v) => s.serialize_f64(*v),
        }
    }
}

impl<'de> Deserialize<'de> for ScaleCfg {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = ScaleCfg;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number > 0 or \"auto\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<ScaleCfg, E> {
                Ok(ScaleCfg::Factor(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<ScaleCfg, E> {
                Ok(ScaleCfg::Factor(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<ScaleCfg, E> {
                Ok(ScaleCfg::Factor(v as f64))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<ScaleCfg, E> {
                if v == "auto" {
                    Ok(ScaleCfg::Auto)
                } else {
                    Err(E::custom(format!(
                        "expected a number > 0 or \"auto\", got \"{v}\""
                    )))
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// `mesh.components`: which connected components reach the Laplacian ("largest", the
/// default, or "all").
pub use crate::mesh::clean::Components as ComponentsCfg;

/// `laplacian.kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LaplacianKind {
    /// Cotangent weights on the mesh as given (PAPER.md §1).
    Cotan,
    /// Sharp & Crane (SGP 2020): intrinsic Delaunay on the tufted cover, mollified.
    #[default]
    Robust,
}

/// The `[laplacian]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LaplacianCfg {
    pub kind: LaplacianKind,
    /// Robust only: mollification δ relative to the mean edge length (robust-laplacian's
    /// `mollify_factor`).
    pub mollify: f64,
}

impl Default for LaplacianCfg {
    fn default() -> Self {
        LaplacianCfg {
            kind: LaplacianKind::default(),
            mollify: 1e-5,
        }
    }
}

/// Default of `mesh.fill_holes`: boundary loops of up to this many edges are closed.
pub const DEFAULT_FILL_HOLES: usize = crate::mesh::holes::DEFAULT_MAX_EDGES;

/// Mesh preprocessing after reading: welding and the standard repairs always run; these
/// keys choose the rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeshCfg {
    /// Keep the largest component (by area) or all of them.
    pub components: ComponentsCfg,
    /// Close boundary loops of at most this many edges (0: fill none).
    pub fill_holes: usize,
    /// Decimate to about this many faces (quadric edge collapse, as the paper's Meshlab
    /// step to 20k), then keep the largest connected component. Absent: no decimation.
    pub target_faces: Option<usize>,
}

impl Default for MeshCfg {
    fn default() -> Self {
        MeshCfg {
            components: ComponentsCfg::default(),
            fill_holes: DEFAULT_FILL_HOLES,
            target_faces: None,
        }
    }
}

/// `cloud.operator`: the Laplacian of a cleaned point cloud.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CloudOperator {
    /// Each point's Delaunay star weights its own spokes (`spectral::star_laplacian`).
    #[default]
    Stars,
    /// The stars' stiffness, each point's mass its restricted Voronoi cell on its tangent
    /// plane (`spectral::star_laplacian_cells`): spectra closer to the surface's (λ1..λ30
    /// of the humans as clouds 1.3% off the meshes', against 1.6%), builds that classify
    /// them less well.
    Cells,
    /// Sharp & Crane's operator exactly as robust-laplacian 1.1 builds it
    /// (`spectral::point_cloud_laplacian`; `laplacian.kind = "cotan"` drops its flips).
    Reference,
}

/// `cloud.denoise`: `"auto"` or a number of passes. A number serialises as before the
/// choice existed, so the cleaned clouds of `denoise = 1` keep their keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(untagged)]
pub enum DenoiseCfg {
    Passes(usize),
    Mode(DenoiseMode),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DenoiseMode {
    /// One pass, kept only where the cloud is noisy (`cloud::Denoise::Auto`).
    Auto,
}

impl Default for DenoiseCfg {
    fn default() -> Self {
        DenoiseCfg::Mode(DenoiseMode::Auto)
    }
}

impl DenoiseCfg {
    /// What is wrong with the value, if anything (`CloudCfg::problem` and `--denoise`).
    pub fn problem(self) -> Option<String> {
        match self {
            DenoiseCfg::Passes(p @ 11..) => {
                Some(format!("must be \"auto\" or 0..=10 passes, got {p}"))
            }
            _ => None,
        }
    }

    pub fn params(self) -> crate::cloud::Denoise {
        match self {
            DenoiseCfg::Passes(p) => crate::cloud::Denoise::Passes(p),
            DenoiseCfg::Mode(DenoiseMode::Auto) => crate::cloud::Denoise::Auto,
        }
    }
}

impl std::str::FromStr for DenoiseCfg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "auto" {
            return Ok(DenoiseCfg::Mode(DenoiseMode::Auto));
        }
        s.parse()
            .map(DenoiseCfg::Passes)
            .map_err(|_| format!("expected \"auto\" or a number of passes, got {s:?}"))
    }
}

impl std::fmt::Display for DenoiseCfg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DenoiseCfg::Passes(p) => write!(f, "{p}"),
            DenoiseCfg::Mode(DenoiseMode::Auto) => f.write_str("auto"),
        }
    }
}

/// The `[cloud]` section: the point-cloud stage, for dataset files with vertices and no
/// faces (`cloud::clean_cloud`, then the operator `cloud.operator` names).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CloudCfg {
    /// Neighbourhood size of the local triangulations and of the surface fit
    /// (robust-laplacian's `n_neighbors`).
    pub neighbors: usize,
    /// Keep the largest linked cluster (outliers and floating clusters dropped) or all points.
    pub components: ComponentsCfg,
    /// The quadric projection that averages noise away: `"auto"` (one pass where the cloud
    /// is noisy) or a number of passes (0: none).
    pub denoise: DenoiseCfg,
    /// A cloud with more points is refused (one line naming the file) before the stage
    /// allocates anything beyond the parsed points.
    pub max_points: usize,
    /// The operator of the cleaned cloud (not part of the cleaned cloud's key).
    pub operator: CloudOperator,
}

impl CloudCfg {
    /// What the cleaned cloud depends on: every field but `operator`.
    pub fn clean_key(&self) -> (usize, ComponentsCfg, DenoiseCfg, usize) {
        (
            self.neighbors,
            self.components,
            self.denoise,
            self.max_points,
        )
    }
}

/// Default of `cloud.max_points`: a scan of 2·10⁶ points takes about a minute and 2 GB in
/// the point-cloud stage on two cores; thin larger ones first.
pub const DEFAULT_MAX_POINTS: usize = 2_000_000;

impl CloudCfg {
    /// The first key of the section out of its range and what is wrong with it (`validate`
    /// reports it after the key; the Python package's `prepare_points` checks its arguments
    /// with it).
    pub fn problem(&self) -> Option<(&'static str, String)> {
        if !(3..=128).contains(&self.neighbors) {
            return Some((
                "cloud.neighbors",
                format!("must be in 3..=128, got {}", self.neighbors),
            ));
        }
        if let Some(what) = self.denoise.problem() {
            return Some(("cloud.denoise", what));
        }
        if self.max_points <= self.neighbors {
            return Some((
                "cloud.max_points",
                format!(
                    "must exceed cloud.neighbors ({}), got {}",
                    self.neighbors, self.max_points
                ),
            ));
        }
        None
    }
}

impl Default for CloudCfg {
    fn default() -> Self {
        CloudCfg {
            neighbors: crate::cloud::DEFAULT_NEIGHBOURS,
            components: ComponentsCfg::default(),
            denoise: DenoiseCfg::default(),
            max_points: DEFAULT_MAX_POINTS,
            operator: CloudOperator::default(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EigenCfg {
    pub k: usize,
    pub shift: f64,
    /// Relative residual tolerance of the eigensolver (see `spectral::eigen`).
    pub tol: f64,
    /// Spectrum slices solved in parallel per mesh (1 = one shift; 0 = chosen per mesh
    /// from the Cholesky factor's size, never above 32,768 vertices,
    /// `spectral::eigen::auto_slices`; see
    /// `spectral::slicing`). Part of the eigen key: the bits differ (to ~1e-13).
    pub slices: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct DescriptorsCfg {
    pub wks: WksCfg,
    pub sihks: SihksCfg,
    pub hks: HksCfg,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WksCfg {
    pub dim: usize,
    pub variance: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SihksCfg {
    pub alpha: f64,
    /// start, end, step of the log_alpha time grid.
    pub t: [f64; 3],
    /// Number of |FFT| bins kept (2..=freqs+1, 1-based).
    pub freqs: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HksCfg {
    /// start, end, step of the log2 time grid.
    pub t: [f64; 3],
}

/// A point descriptor that can be pooled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Descriptor {
    Wks,
    Sihks,
    Hks,
}

impl Descriptor {
    pub fn name(self) -> &'static str {
        match self {
            Descriptor::Wks => "wks",
            Descriptor::Sihks => "sihks",
            Descriptor::Hks => "hks",
        }
    }
}

impl fmt::Display for Descriptor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PoolingCfg {
    /// Pooled descriptors concatenated (and L2-normalised) into the shape descriptor.
    pub combine: Vec<Descriptor>,
}

/// A hyperparameter that is fixed or left to the search (`"auto"`, PAPER.md §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Tunable {
    Auto,
    Fixed(usize),
}

impl Tunable {
    /// The fixed value, `None` for `"auto"`.
    pub fn fixed(self) -> Option<usize> {
        match self {
            Tunable::Auto => None,
            Tunable::Fixed(v) => Some(v),
        }
    }
    pub fn is_auto(self) -> bool {
        self == Tunable::Auto
    }
}

impl fmt::Display for Tunable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Tunable::Auto => f.write_str("auto"),
            Tunable::Fixed(v) => write!(f, "{v}"),
        }
    }
}

impl From<usize> for Tunable {
    fn from(v: usize) -> Self {
        Tunable::Fixed(v)
    }
}

impl Serialize for Tunable {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Tunable::Auto => s.serialize_str("auto"),
            Tunable::Fixed(v) => s.serialize_u64(*v as u64),
        }
    }
}

impl<'de> Deserialize<'de> for Tunable {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Tunable;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a non-negative integer or \"auto\"")
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Tunable, E> {
                usize::try_from(v)
                    .map(Tunable::Fixed)
                    .map_err(|_| E::custom(format!("{v} is too large")))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Tunable, E> {
                if v < 0 {
                    return Err(E::custom(format!(
                        "expected a non-negative integer or \"auto\", got {v}"
                    )));
                }
                self.visit_u64(v as u64)
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Tunable, E> {
                if v == "auto" {
                    Ok(Tunable::Auto)
                } else {
                    Err(E::custom(format!(
                        "expected a non-negative integer or \"auto\", got \"{v}\""
                    )))
                }
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LearnMethod {
    Lmnn,
    None,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnCfg {
    pub method: LearnMethod,
    /// Target neighbours per training shape (or "auto": chosen by the search).
    pub k: Tunable,
    pub outdim: Tunable,
    pub max_iter: Tunable,
    pub mu: f64,
    /// Also evaluate WKS alone, siHKS alone and CSD, each without and with LMNN (Table 3).
    pub ablation: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalCfg {
    pub train_ratio: f64,
    pub splits: usize,
    pub seed: u64,
    /// k of the kNN classifier at test time (or "auto": chosen by the search).
    pub knn: Tunable,
}

fn default_resolution() -> usize {
    48
}

impl LearnCfg {
    /// Training shapes per class that learning needs: LMNN with k target neighbours needs
    /// k + 1 (with k = "auto", the smallest k the search tries, 1); 1 without learning.
    pub fn min_train(&self) -> usize {
        match self.method {
            LearnMethod::Lmnn => self.k.fixed().unwrap_or(1) + 1,
            LearnMethod::None => 1,
        }
    }
}

impl EigenCfg {
    /// The eigensolver parameters this section sets (the restart budget is the solver's).
    pub fn params(&self) -> crate::spectral::EigenParams {
        crate::spectral::EigenParams {
            k: self.k,
            shift: self.shift,
            tol: self.tol,
            slices: self.slices,
            ..crate::spectral::EigenParams::default()
        }
    }
}

impl Default for EigenCfg {
    fn default() -> Self {
        EigenCfg {
            k: 100,
            shift: -1e-5,
            tol: 1e-8,
            slices: 0,
        }
    }
}
impl Default for WksCfg {
    fn default() -> Self {
        WksCfg {
            dim: 100,
            variance: 6.0,
        }
    }
}
impl Default for SihksCfg {
    fn default() -> Self {
        SihksCfg {
            alpha: 2.0,
            t: [1.0, 20.0, 0.2],
            freqs: 50,
        }
    }
}
impl Default for HksCfg {
    fn default() -> Self {
        HksCfg {
            t: [5.0, 16.0, 0.2],
        }
    }
}
impl Default for PoolingCfg {
    fn default() -> Self {
        PoolingCfg {
            combine: vec![Descriptor::Wks, Descriptor::Sihks],
        }
    }
}
impl Default for LearnCfg {
    fn default() -> Self {
        LearnCfg {
            method: LearnMethod::Lmnn,
            k: Tunable::Fixed(2),
            outdim: Tunable::Fixed(44),
            max_iter: Tunable::Fixed(100),
            mu: 0.5,
            ablation: false,
        }
    }
}
impl Default for EvalCfg {
    fn default() -> Self {
        EvalCfg {
            train_ratio: 0.4,
            splits: 5,
            seed: 0,
            knn: Tunable::Fixed(1),
        }
    }
}

/// Number of samples of a `start, end, step` grid: round((end − start)/step) + 1.
pub fn grid_len(t: [f64; 3]) -> usize {
    (((t[1] - t[0]) / t[2]).round() as usize) + 1
}

impl Pipeline {
    /// Dimension of one pooled descriptor.
    pub fn descriptor_dim(&self, d: Descriptor) -> usize {
        match d {
            Descriptor::Wks => self.descriptors.wks.dim,
            Descriptor::Sihks => self.descriptors.sihks.freqs,
            Descriptor::Hks => grid_len(self.descriptors.hks.t),
        }
    }

    /// Dimension of the combined shape descriptor.
    pub fn combined_dim(&self) -> usize {
        self.pooling
            .combine
            .iter()
            .map(|&d| self.descriptor_dim(d))
            .sum()
    }
}

/// A loaded pipeline: the validated parameters, absolute paths, and where it came from.
#[derive(Debug, Clone)]
pub struct LoadedPipeline {
    pub pipeline: Pipeline,
    pub file: PathBuf,
    /// The `--set` overrides applied, in order (recorded in summaries).
    pub overrides: Vec<(String, String)>,
}

/// Parses and validates a pipeline file, applies `--set KEY=VALUE` overrides (validated the
/// same way), and resolves relative dataset paths against the pipeline file's folder.
pub fn load(path: &Path, sets: &[String]) -> Result<LoadedPipeline, ConfigError> {
    let origin = path.display().to_string();
    let text =
        std::fs::read_to_string(path).map_err(|e| err(&origin, format!("cannot read: {e}")))?;
    parse(
        &text,
        &origin,
        path.parent().unwrap_or(Path::new(".")),
        sets,
    )
    .map(|pipeline| {
        let overrides = sets.iter().filter_map(|s| split_set(s).ok()).collect();
        LoadedPipeline {
            pipeline,
            file: path.to_path_buf(),
            overrides,
        }
    })
}

/// [`load`] on text already read; `base` resolves relative paths.
pub fn parse(
    text: &str,
    origin: &str,
    base: &Path,
    sets: &[String],
) -> Result<Pipeline, ConfigError> {
    // First the file alone, so that its errors carry line numbers.
    let mut p: Pipeline = toml::from_str(text).map_err(|e| err(origin, toml_message(&e, text)))?;
    p.validate(origin)?;
    if !sets.is_empty() {
        let mut table: toml::Table =
            toml::from_str(text).map_err(|e| err(origin, toml_message(&e, text)))?;
        for s in sets {
            let set_origin = format!("--set {s}");
            let (key, value) = split_set(s).map_err(|m| err(&set_origin, m))?;
            apply_set(&mut table, &key, parse_value(&value)).map_err(|m| err(&set_origin, m))?;
            p = toml::Value::Table(table.clone())
                .try_into()
                .map_err(|e: toml::de::Error| err(&set_origin, e.message().trim().to_string()))?;
            p.validate(&set_origin)?;
        }
    }
    let imported = p
        .dataset
        .descriptors
        .iter_mut()
        .flat_map(|m| m.values_mut());
    for path in [&mut p.dataset.meshes, &mut p.dataset.labels]
        .into_iter()
        .flatten()
        .chain(imported)
    {
        if path.is_relative() {
            *path = base.join(&*path);
        }
    }
    Ok(p)
}

fn toml_message(e: &toml::de::Error, text: &str) -> String {
    let msg = e.message().trim().replace('\n', " ");
    match e.span() {
        Some(span) => {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            format!("line {line}: {msg}")
        }
        None => msg,
    }
}

/// Splits `KEY=VALUE`.
pub fn split_set(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((k, v)) if !k.trim().is_empty() => Ok((k.trim().to_string(), v.trim().to_string())),
        _ => Err("expected KEY=VALUE, e.g. --set descriptors.wks.variance=4.5".into()),
    }
}

/// A `--set` value: any TOML value (`4.5`, `"x"`, `[1, 2]`, `true`); `a|b|c` is a list of
/// strings; anything else is taken as a bare string.
pub fn parse_value(v: &str) -> toml::Value {
    if let Ok(mut t) = toml::from_str::<toml::Table>(&format!("v = {v}")) {
        if let Some(x) = t.remove("v") {
            return x;
        }
    }
    if v.contains('|') {
        return toml::Value::Array(
            v.split('|')
                .map(|s| toml::Value::String(s.trim().into()))
                .collect(),
        );
    }
    toml::Value::String(v.to_string())
}

fn apply_set(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut cur = table;
    for (i, part) in parts.iter().enumerate() {
        if part.is_empty() {
            return Err(format!(
                "`{key}` is not a dotted key like descriptors.wks.variance"
            ));
        }
        if i + 1 == parts.len() {
            cur.insert(part.to_string(), value);
            return Ok(());
        }
        let next = cur
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()));
        cur = match next {
            toml::Value::Table(t) => t,
            _ => return Err(format!("`{}` is not a table", parts[..=i].join("."))),
        };
    }
    Ok(())
}

/// Canonical view of a pipeline as a flat map `dotted.key -> value` (for summaries/sweeps).
pub fn flat_value(p: &Pipeline, key: &str) -> Option<serde_json::Value> {
    let mut v = serde_json::to_value(p).ok()?;
    for part in key.split('.') {
        v = v.get(part)?.clone();
    }
    Some(v)
}

/// Every scalar key of the schema, for documentation and error hints.
pub fn known_keys() -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let p = Pipeline {
        name: String::new(),
        dataset: DatasetCfg {
            meshes: None,
            labels: None,
            label_regex: None,
            scale: ScaleCfg::Auto,
            generate: None,
            descriptors: None,
        },
        cloud: CloudCfg::default(),
        mesh: Default::default(),
        laplacian: Default::default(),
        eigen: Default::default(),
        descriptors: Default::default(),
        pooling: Default::default(),
        learn: Default::default(),
        eval: Default::default(),
        cache: Default::default(),
    };
    fn walk(prefix: &str, v: &serde_json::Value, out: &mut BTreeMap<String, String>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&key, x, out);
                }
            }
            other => {
                out.insert(prefix.to_string(), other.to_string());
            }
        }
    }
    if let Ok(v) = serde_json::to_value(&p) {
        walk("", &v, &mut out);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: &str = r#"
name = "t"
[dataset]
meshes = "m"
labels = "m/x.cla"
"#;

    fn p(text: &str, sets: &[&str]) -> Result<Pipeline, ConfigError> {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        parse(text, "t.toml", Path::new("/base"), &sets)
    }

    #[test]
    fn defaults_are_the_papers() {
        let x = p(MIN, &[]).unwrap();
        assert_eq!(x.eigen.k, 100);
        assert_eq!(x.descriptors.wks.variance, 6.0);
        assert_eq!(x.combined_dim(), 150);
        assert_eq!(grid_len(x.descriptors.sihks.t), 96);
        assert_eq!(x.dataset.meshes.unwrap(), Path::new("/base/m"));
    }

    #[test]
    fn real_world_defaults_and_their_keys() {
        let x = p(MIN, &[]).unwrap();
        assert_eq!(x.dataset.scale, ScaleCfg::Auto);
        assert_eq!(x.mesh.components, ComponentsCfg::Largest);
        assert_eq!(x.mesh.fill_holes, DEFAULT_FILL_HOLES);
        assert_eq!(x.laplacian.kind, LaplacianKind::Robust);
        let x = p(
            MIN,
            &[
                "dataset.scale=53.7",
                "mesh.components=all",
                "laplacian.kind=cotan",
                "mesh.fill_holes=0",
            ],
        )
        .unwrap();
        assert_eq!(x.dataset.scale, ScaleCfg::Factor(53.7));
        assert_eq!(x.mesh.components, ComponentsCfg::All);
        assert_eq!(x.laplacian.kind, LaplacianKind::Cotan);
        assert_eq!(x.mesh.fill_holes, 0);
        assert_eq!(
            p(MIN, &["dataset.scale=2"]).unwrap().dataset.scale,
            ScaleCfg::Factor(2.0)
        );
        assert_eq!(
            p(MIN, &["dataset.scale=auto"]).unwrap().dataset.scale,
            ScaleCfg::Auto
        );
        for bad in ["dataset.scale=0", "dataset.scale=-1", "dataset.scale=big"] {
            let e = p(MIN, &[bad]).unwrap_err().to_string();
            assert!(e.contains("dataset.scale"), "{bad}: {e}");
        }
        let e = p(MIN, &["laplacian.kind=fancy"]).unwrap_err().to_string();
        assert!(e.contains("fancy"), "{e}");
        assert_eq!(
            flat_value(&x, "dataset.scale"),
            Some(serde_json::json!(53.7))
        );
    }

    #[test]
    fn unknown_key_names_line_and_key() {
        let e = p(&format!("{MIN}\n[descriptors.wks]\nvarianse = 3\n"), &[]).unwrap_err();
        assert!(e.to_string().starts_with("t.toml: line 8:"), "{e}");
        assert!(e.to_string().contains("varianse"), "{e}");
    }

    #[test]
    fn wrong_type_is_reported() {
        let e = p(&format!("{MIN}\n[eigen]\nk = \"many\"\n"), &[]).unwrap_err();
        assert!(e.to_string().contains("line 8"), "{e}");
    }

    #[test]
    fn range_errors_name_the_key() {
        for (set, key) in [
            ("descriptors.wks.variance=0", "descriptors.wks.variance"),
            ("eigen.k=0", "eigen.k"),
            ("eigen.slices=9", "eigen.slices"),
            ("eval.train_ratio=1.0", "eval.train_ratio"),
            ("eval.splits=0", "eval.splits"),
            ("learn.outdim=151", "learn.outdim"),
            ("descriptors.sihks.freqs=96", "descriptors.sihks.freqs"),
        ] {
            let e = p(MIN, &[set]).unwrap_err().to_string();
            assert!(e.starts_with(&format!("--set {set}: {key}")), "{e}");
        }
    }

    #[test]
    fn set_overrides_with_the_same_validation() {
        let x = p(
            MIN,
            &["descriptors.wks.variance=4.5", "pooling.combine=wks|hks"],
        )
        .unwrap();
        assert_eq!(x.descriptors.wks.variance, 4.5);
        assert_eq!(x.pooling.combine, vec![Descriptor::Wks, Descriptor::Hks]);
        let e = p(MIN, &["descriptors.wks.varianc=4.5"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field `varianc`"), "{e}");
        let e = p(MIN, &["novalue"]).unwrap_err().to_string();
        assert!(e.contains("KEY=VALUE"), "{e}");
    }

    #[test]
    fn tunables_accept_auto_in_file_and_set() {
        let x = p(
            &format!("{MIN}\n[learn]\nk = \"auto\"\nmax_iter = 7\n"),
            &["learn.outdim=auto", "eval.knn=auto"],
        )
        .unwrap();
        assert_eq!(x.learn.k, Tunable::Auto);
        assert_eq!(x.learn.outdim, Tunable::Auto);
        assert_eq!(x.learn.max_iter, Tunable::Fixed(7));
        assert_eq!(x.eval.knn, Tunable::Auto);
        assert_eq!(flat_value(&x, "learn.k"), Some(serde_json::json!("auto")));
        assert_eq!(flat_value(&x, "learn.max_iter"), Some(serde_json::json!(7)));
        let e = p(&format!("{MIN}\n[learn]\nk = \"many\"\n"), &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 8") && e.contains("\"auto\""), "{e}");
        let e = p(MIN, &["eval.knn=0"]).unwrap_err().to_string();
        assert!(
            e.starts_with("--set eval.knn=0: eval.knn must be >= 1"),
            "{e}"
        );
        let e = p(MIN, &["learn.k=-2"]).unwrap_err().to_string();
        assert!(e.contains("non-negative"), "{e}");
    }

    #[test]
    fn imported_descriptors_replace_meshes() {
        let text = "name = \"t\"\n[dataset]\nlabels = \"x.cla\"\ndescriptors = { wks = \"w.csv\", sihks = \"s.csv\" }\n";
        let x = p(text, &["learn.outdim=400"]).unwrap();
        let files = x.dataset.descriptors.unwrap();
        assert_eq!(files[&Descriptor::Wks], Path::new("/base/w.csv"));
        // outdim is checked against the CSVs' dimension once they are read.
        assert_eq!(x.learn.outdim, Tunable::Fixed(400));
        let e = p(&format!("{text}meshes = \"m\"\n"), &[]).unwrap_err();
        assert!(
            e.to_string().contains("dataset.descriptors conflicts"),
            "{e}"
        );
        let e = p(&text.replace("labels = \"x.cla\"\n", ""), &[]).unwrap_err();
        assert!(e.to_string().contains("dataset.labels is missing"), "{e}");
        let e = p(text, &["pooling.combine=wks|hks"]).unwrap_err();
        assert!(e.to_string().contains("has no hks file"), "{e}");
        let e = p(MIN, &["learn.ablation=true", "learn.method=none"]).unwrap_err();
        assert!(e.to_string().contains("learn.ablation needs"), "{e}");
    }

    #[test]
    fn known_keys_cover_the_schema() {
        let k = known_keys();
        assert!(k.contains_key("descriptors.wks.variance"));
        assert!(k.contains_key("eval.knn"));
    }
}
