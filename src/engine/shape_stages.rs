//! The per-shape stages: mesh, thumbnail, laplacian, eigen, point descriptors, pooled, their
//! keys ([`shape_keys`]) and the chain ([`ensure_shape`]); the automatic dataset scale.
use super::artifacts::*;
use super::config::{
    CloudCfg, CloudOperator, ComponentsCfg, Descriptor, LaplacianCfg, LaplacianKind, MeshCfg,
    PointStore, SihksCfg,
};
use super::db::*;
use super::key::Key;
use super::version;
use crate::descriptors::{self, PointDescriptors};
use crate::mesh::{self, Mesh, MeshFormat};
use crate::spectral::{self, Eigenpairs, Laplacian};
use std::sync::Arc;
use std::time::Instant;

// The per-shape chain is plain functions, not salsa queries: its keys are derived straight
// from the inputs (a few blake3 hashes, no I/O), so nothing per shape stays in memory once a
// shape is done (salsa's memo, dependency edges and interned arguments of each per-shape
// query cost ~2 KB per shape, 40 MB at 20,000 shapes). A dataset query that needs per-shape
// keys derives them the same way, so salsa records its reads of the settings and of each
// shape's content, and it re-runs exactly when one of those changes.

/// Key of the cleaned mesh: the file's content and the `[mesh]` section (the scale is not
/// in it: it is applied from the point descriptors on).
///
/// A point cloud's first artifact (stored under the same stage) is the cleaned cloud, keyed
/// by the `[cloud]` section instead.
pub fn mesh_key(db: &dyn Db, settings: Settings, shape: ShapeInput) -> Key {
    if shape.cloud(db) {
        return Key::derive(
            "cloud",
            version::CLOUD,
            &settings.cloud(db).clean_key(),
            &[shape.content(db)],
        );
    }
    Key::derive(
        "mesh",
        version::MESH,
        settings.mesh(db),
        &[shape.content(db)],
    )
}

pub fn load_mesh(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
) -> Result<Arc<MeshArtifact>, StageError> {
    let key = mesh_key(db, settings, shape);
    produce(db, "mesh", key, || compute_mesh(db, settings, shape))
}

fn compute_mesh(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
) -> Result<MeshArtifact, StageError> {
    let path = shape.path(db);
    let at = origin(db, shape);
    let bytes = std::fs::read(path)
        .map_err(|e| StageError::new(&at, "mesh", format!("cannot read: {e}")))?;
    if Key::of_bytes(&bytes) != shape.content(db) {
        return Err(StageError::new(
            &at,
            "mesh",
            "the file changed during the build; run it again",
        ));
    }
    let format = MeshFormat::from_path(path).ok_or_else(|| {
        StageError::new(
            &at,
            "mesh",
            "unknown mesh format (expected .obj, .off, .ply or .stl)",
        )
    })?;
    let raw = mesh::parse_mesh(&bytes, format).map_err(|e| StageError::new(&at, "mesh", e))?;
    if raw.faces.is_empty() != shape.cloud(db) {
        return Err(StageError::new(
            &at,
            "mesh",
            "the header and the data disagree about whether the file has faces",
        ));
    }
    let mut notes = Vec::new();
    let m = prepare_shape(raw, settings.mesh(db), settings.cloud(db), &at, &mut notes)?;
    for n in &notes {
        db.ctx().log.note(n.clone());
        db.ctx().observer.note(n);
    }
    Ok(MeshArtifact { mesh: m, notes })
}

/// The first stage's work on a parsed file: [`prepare_cloud`] for a file without faces,
/// [`prepare_mesh`] otherwise.
pub fn prepare_shape(
    raw: Mesh,
    mesh: &MeshCfg,
    cloud: &CloudCfg,
    at: &str,
    notes: &mut Vec<String>,
) -> Result<Mesh, StageError> {
    if raw.faces.is_empty() {
        prepare_cloud(raw, cloud, at, notes)
    } else {
        prepare_mesh(raw, mesh, at, notes)
    }
}

/// The mesh stage's work on a parsed mesh (also what `csd spectrum` runs), each change one
/// note: weld coincident vertices (within `mesh::weld::WELD_TOL_REL` of the bounding-box
/// diagonal), the standard repairs, the largest component (`mesh.components`), hole filling
/// (`mesh.fill_holes`), decimation (`mesh.target_faces`). Isolated vertices and zero-area
/// remnants never reach the Laplacian.
pub fn prepare_mesh(
    raw: Mesh,
    cfg: &MeshCfg,
    at: &str,
    notes: &mut Vec<String>,
) -> Result<Mesh, StageError> {
    let params = mesh::clean::CleanParams {
        components: cfg.components,
        ..Default::default()
    };
    let (mut m, report) =
        mesh::clean::clean(raw, &params).map_err(|e| StageError::new(at, "mesh", e))?;
    if !report.is_empty() {
        notes.push(format!("{at}: repaired: {report}"));
    }
    if cfg.fill_holes > 0 {
        let (filled, holes) = mesh::holes::fill_holes(&m, cfg.fill_holes);
        if !holes.is_closed() {
            notes.push(format!("{at}: {holes}"));
        }
        m = filled;
    }
    if let Some(target) = cfg.target_faces {
        m = decimate_mesh(m, target, at, notes)?;
    }
    let components = mesh::repair::connected_components(&m);
    if components > 1 {
        notes.push(format!(
            "{at}: note: {components} connected components (each adds a zero eigenvalue)"
        ));
    }
    let nm = mesh::repair::non_manifold_edges(&m);
    if nm > 0 {
        notes.push(format!("{at}: note: {nm} non-manifold edges"));
    }
    Ok(m)
}

/// The point-cloud stage's work on a parsed cloud (also what `csd spectrum` runs): the size
/// check (`cloud.max_points`), then `cloud::clean_cloud` (duplicates merged, outlier
/// clusters dropped with `cloud.components = "largest"`, the surface projection as
/// `cloud.denoise` says), each change one note. The result is a mesh without faces: the
/// cleaned points, whose operator the Laplacian stage builds.
pub fn prepare_cloud(
    raw: Mesh,
    cfg: &CloudCfg,
    at: &str,
    notes: &mut Vec<String>,
) -> Result<Mesh, StageError> {
    let n = raw.vertices.len();
    if n > cfg.max_points {
        return Err(StageError::new(
            at,
            "mesh",
            format!(
                "the cloud has {n} points, more than cloud.max_points = {}; thin it first \
                 (e.g. a voxel-grid filter) or raise cloud.max_points",
                cfg.max_points
            ),
        ));
    }
    let params = crate::cloud::CleanParams {
        neighbours: cfg.neighbors,
        largest_cluster: cfg.components == ComponentsCfg::Largest,
        denoise: cfg.denoise.params(),
    };
    let (points, report) = crate::cloud::clean_cloud(&raw.vertices, &params)
        .map_err(|e| StageError::new(at, "mesh", e))?;
    notes.push(format!("{at}: point cloud of {n} points"));
    if !report.is_empty() {
        notes.push(format!("{at}: cleaned: {report}"));
    }
    Ok(Mesh {
        vertices: points,
        faces: Vec::new(),
    })
}

/// `mesh.target_faces`: quadric edge collapse, then the largest component, then the
/// standard repairs again (a collapse can leave a degenerate or duplicate face).
fn decimate_mesh(
    m: Mesh,
    target: usize,
    at: &str,
    notes: &mut Vec<String>,
) -> Result<Mesh, StageError> {
    let (d, r) = mesh::decimate::decimate(&m, target);
    if r.faces_after != r.faces_before {
        notes.push(format!(
            "{at}: decimated {} → {} faces (target {target})",
            r.faces_before, r.faces_after
        ));
    }
    let (d, dropped) = mesh::decimate::largest_component(&d);
    if dropped > 0 {
        notes.push(format!(
            "{at}: kept the largest component, dropped {dropped} other(s)"
        ));
    }
    let (d, report) = mesh::repair::repair(d).map_err(|e| StageError::new(at, "mesh", e))?;
    if !report.is_empty() {
        notes.push(format!("{at}: repaired after decimation: {report}"));
    }
    Ok(d)
}

/// Key of a shape's thumbnail: the cleaned mesh's key and the view (size and angles). Not
/// part of [`shape_keys`]: a plain build never computes one; reports and `csd query
/// --report` ask for them.
pub fn thumbnail_key(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    view: &crate::render::ViewParams,
) -> Key {
    Key::derive(
        "thumbnail",
        version::THUMBNAIL,
        view,
        &[mesh_key(db, settings, shape)],
    )
}

/// The shape's thumbnail, drawn from its (cached) cleaned mesh when not stored yet.
pub fn load_thumbnail(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    view: &crate::render::ViewParams,
) -> Result<Arc<ThumbnailArtifact>, StageError> {
    let key = thumbnail_key(db, settings, shape, view);
    produce(db, "thumbnail", key, || {
        let m = load_mesh(db, settings, shape)?;
        let png = crate::render::render_png(&m.mesh, view)
            .map_err(|e| StageError::new(origin(db, shape), "thumbnail", e))?;
        Ok(ThumbnailArtifact { png })
    })
}

fn laplacian_key_of(db: &dyn Db, settings: Settings, shape: ShapeInput, mesh: Key) -> Key {
    let cloud = settings.cloud(db);
    if shape.cloud(db) && cloud.operator != CloudOperator::Reference {
        // "sheet": stars on each point's own sheet, neighbours at their 3D distances;
        // then the neighbours of their normals.
        let stars = (
            "cloud-stars",
            "sheet",
            cloud.neighbors,
            spectral::NORMAL_NEIGHBOURS,
        );
        return match cloud.operator {
            // The stars' weights, the mass from tangent-plane cells of this radius.
            CloudOperator::Cells => Key::derive(
                "laplacian",
                version::LAPLACIAN,
                &(stars, ("cells", crate::cloud::cells::CELL_RADIUS)),
                &[mesh],
            ),
            _ => Key::derive("laplacian", version::LAPLACIAN, &stars, &[mesh]),
        };
    }
    let c = settings.laplacian(db);
    match c.kind {
        // The cotangent operator's key is what it was before `laplacian.kind` existed.
        LaplacianKind::Cotan => Key::derive(
            "laplacian",
            version::LAPLACIAN,
            &"cotangent+lumped",
            &[mesh],
        ),
        LaplacianKind::Robust => Key::derive(
            "laplacian",
            version::LAPLACIAN,
            &("robust", c.mollify),
            &[mesh],
        ),
    }
}

pub fn laplacian_key(db: &dyn Db, settings: Settings, shape: ShapeInput) -> Key {
    laplacian_key_of(db, settings, shape, mesh_key(db, settings, shape))
}

pub fn load_laplacian(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
) -> Result<Arc<Laplacian>, StageError> {
    let key = laplacian_key(db, settings, shape);
    produce(db, "laplacian", key, || {
        compute_laplacian(db, settings, shape)
    })
}

fn compute_laplacian(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
) -> Result<Laplacian, StageError> {
    let m = load_mesh(db, settings, shape)?;
    laplacian_of(&m.mesh, settings.laplacian(db), settings.cloud(db))
        .map_err(|e| StageError::new(origin(db, shape), "laplacian", e))
}

/// The operator `laplacian.kind` names. A mesh without faces is a cleaned point cloud,
/// whose operator `cloud.operator` names (`cloud.neighbors` neighbours each): by default
/// the star Laplacian (`spectral::star_laplacian`); with `"reference"`, Sharp & Crane's
/// point-cloud Laplacian (`spectral::point_cloud_laplacian`) for the robust kind and the
/// cotangent Laplacian of the same union of local triangulations, divided by 3 the same
/// way, for the cotangent kind.
pub fn laplacian_of(
    m: &Mesh,
    c: &LaplacianCfg,
    cloud: &CloudCfg,
) -> Result<Laplacian, spectral::SpectralError> {
    if m.faces.is_empty() {
        match cloud.operator {
            CloudOperator::Stars => return spectral::star_laplacian(&m.vertices, cloud.neighbors),
            CloudOperator::Cells => {
                return spectral::star_laplacian_cells(&m.vertices, cloud.neighbors)
            }
            CloudOperator::Reference => {}
        }
        return match c.kind {
            LaplacianKind::Robust => {
                spectral::point_cloud_laplacian(&m.vertices, cloud.neighbors, c.mollify)
            }
            LaplacianKind::Cotan => {
                spectral::cloud_cotangent_laplacian(&m.vertices, cloud.neighbors)
            }
        };
    }
    match c.kind {
        LaplacianKind::Cotan => spectral::cotangent_laplacian(m),
        LaplacianKind::Robust => spectral::robust_laplacian(m, c.mollify),
    }
}

fn eigen_key_of(db: &dyn Db, settings: Settings, laplacian: Key) -> Key {
    Key::derive("eigen", version::EIGEN, settings.eigen(db), &[laplacian])
}

pub fn eigen_key(db: &dyn Db, settings: Settings, shape: ShapeInput) -> Key {
    eigen_key_of(db, settings, laplacian_key(db, settings, shape))
}

pub fn load_eigen(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
) -> Result<Arc<StoredEigen>, StageError> {
    let key = eigen_key(db, settings, shape);
    produce(db, "eigen", key, || compute_eigen(db, settings, shape))
}

fn compute_eigen(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
) -> Result<StoredEigen, StageError> {
    let lap = load_laplacian(db, settings, shape)?;
    let cfg = settings.eigen(db);
    let n = lap.mass.len();
    if cfg.k >= n {
        let msg = format!(
            "eigen.k = {} needs more than {} vertices; the mesh has {n}",
            cfg.k, cfg.k
        );
        return Err(StageError::new(origin(db, shape), "eigen", msg));
    }
    let (pairs, area) = unit_area_eigenpairs(&lap, &cfg.params())
        .map_err(|e| StageError::new(origin(db, shape), "eigen", e))?;
    Ok(StoredEigen::from_pairs(&pairs, area))
}

/// The smallest eigenpairs of the shape rescaled to unit area (mass B / area, area = Σ B):
/// the stored, scale-free form (see [`StoredEigen`]). Returns them with the area.
pub fn unit_area_eigenpairs(
    lap: &Laplacian,
    params: &spectral::EigenParams,
) -> Result<(Eigenpairs, f64), spectral::SpectralError> {
    let area: f64 = lap.mass.iter().sum();
    let unit = Laplacian {
        stiffness: lap.stiffness.clone(),
        mass: lap.mass.iter().map(|&m| m / area).collect(),
    };
    Ok((spectral::smallest_eigenpairs_owned(unit, params)?, area))
}

/// The stage name of a point descriptor.
pub fn point_stage(d: Descriptor) -> &'static str {
    d.name()
}

fn point_key_of(db: &dyn Db, settings: Settings, d: Descriptor, eigen: Key) -> Key {
    let s = settings.scale(db);
    match d {
        Descriptor::Wks => Key::derive("wks", version::WKS, &(settings.wks(db), s), &[eigen]),
        Descriptor::Sihks => {
            Key::derive("sihks", version::SIHKS, &(settings.sihks(db), s), &[eigen])
        }
        Descriptor::Hks => Key::derive("hks", version::HKS, &(settings.hks(db), s), &[eigen]),
    }
}

pub fn point_key(db: &dyn Db, settings: Settings, shape: ShapeInput, d: Descriptor) -> Key {
    point_key_of(db, settings, d, eigen_key(db, settings, shape))
}

/// A shape's point descriptors in f64: from the in-process memo, a stored f64 artifact
/// (the same bits as computing them: the input is the stored eigen artifact), or computed.
/// A computed value is recorded under the point key whatever `cache.point_descriptors`
/// says, stored as computed with "f64", rounded to f32 under [`point_f32_key`] with "f32",
/// not at all with "none"; it is memoised for the pooling that follows either way. Pooling
/// never reads the f32 copy, so no value downstream depends on the setting.
pub fn load_point(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    d: Descriptor,
) -> Result<Arc<PointDescriptors>, StageError> {
    let key = point_key(db, settings, shape, d);
    let stage = point_stage(d);
    let mode = settings.points(db);
    if mode == PointStore::F64 {
        return produce(db, stage, key, || compute_point(db, settings, shape, d));
    }
    let ctx = db.ctx();
    if let Ok(Some(v)) = ctx.store.get::<PointDescriptors>(stage, &key) {
        return Ok(v);
    }
    let t0 = Instant::now();
    let value = compute_point(db, settings, shape, d)?;
    if mode == PointStore::F32 {
        store_point_f32(db, stage, key, &value)?;
    }
    ctx.log.computed(stage, key, t0.elapsed());
    let value = Arc::new(value);
    ctx.store.remember(stage, &key, value.clone());
    Ok(value)
}

/// Where the f32 copy of the point descriptors with (f64) key `point` is stored (same
/// stage folder, its own key, so an f64 artifact of the same descriptors never clashes).
pub fn point_f32_key(point: Key) -> Key {
    Key::derive("point-f32", 1, &(), &[point])
}

fn store_point_f32(
    db: &dyn Db,
    stage: &'static str,
    point: Key,
    v: &PointDescriptors,
) -> Result<(), StageError> {
    let f32s = PointDescriptorsF32 {
        n: v.n,
        dim: v.dim,
        data: v.data.iter().map(|&x| x as f32).collect(),
    };
    db.ctx()
        .store
        .put(stage, &point_f32_key(point), &f32s)
        .map(|_| ())
        .map_err(|e| StageError::new("cache", stage, e))
}

fn compute_point(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    d: Descriptor,
) -> Result<PointDescriptors, StageError> {
    let e = load_eigen(db, settings, shape)?;
    let (values, vectors) = e.at_scale(settings.scale(db));
    let at = origin(db, shape);
    match d {
        Descriptor::Wks => {
            let c = settings.wks(db);
            let p = descriptors::WksParams {
                dim: c.dim,
                variance: c.variance,
            };
            descriptors::wks(&values, &vectors, e.n, &p)
        }
        Descriptor::Sihks => {
            let c = settings.sihks(db);
            let p = descriptors::SihksParams {
                alpha: c.alpha,
                t: c.t,
                freqs: c.freqs,
            };
            descriptors::sihks(&values, &vectors, e.n, &p)
        }
        Descriptor::Hks => {
            let c = settings.hks(db);
            let p = descriptors::HksParams { t: c.t };
            descriptors::hks(&values, &vectors, e.n, &p)
        }
    }
    .map_err(|e| StageError::new(&at, point_stage(d), e))
    .and_then(|x: PointDescriptors| {
        if x.data.iter().all(|v| v.is_finite()) {
            Ok(x)
        } else {
            Err(StageError::new(
                at,
                point_stage(d),
                "descriptor has non-finite values",
            ))
        }
    })
}

fn pooled_key_of(d: Descriptor, point: Key, laplacian: Key) -> Key {
    let normalise_points = d == Descriptor::Wks;
    Key::derive(
        "pooled",
        version::POOLED,
        &(d, normalise_points),
        &[point, laplacian],
    )
}

pub fn pooled_key(db: &dyn Db, settings: Settings, shape: ShapeInput, d: Descriptor) -> Key {
    let lap = laplacian_key(db, settings, shape);
    let point = point_key_of(db, settings, d, eigen_key_of(db, settings, lap));
    pooled_key_of(d, point, lap)
}

pub fn load_pooled(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    d: Descriptor,
) -> Result<Arc<Vec<f64>>, StageError> {
    let key = pooled_key(db, settings, shape, d);
    produce(db, "pooled", key, || compute_pooled(db, settings, shape, d))
}

fn compute_pooled(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    d: Descriptor,
) -> Result<Vec<f64>, StageError> {
    let point = load_point(db, settings, shape, d)?;
    let lap = load_laplacian(db, settings, shape)?;
    // PAPER.md §3: WKS point vectors are L2-normalised before pooling, siHKS (and HKS) not.
    descriptors::pool(&point, &lap.mass, d == Descriptor::Wks)
        .map_err(|e| StageError::new(origin(db, shape), "pooled", e))
}

/// The keys of one shape's whole chain (what the build counts as needed).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShapeKeys {
    pub mesh: Key,
    pub laplacian: Key,
    pub eigen: Key,
    pub point: Vec<(Descriptor, Key)>,
    pub pooled: Vec<(Descriptor, Key)>,
}

impl ShapeKeys {
    /// Every (stage, key) of the chain in a fixed order: mesh, laplacian, eigen, then per
    /// descriptor its point stage and its pooled artifact. [`Computed`] bits follow it.
    pub fn artifacts(&self) -> impl Iterator<Item = (&'static str, Key)> + '_ {
        let pairs = self
            .point
            .iter()
            .zip(&self.pooled)
            .flat_map(|(&(d, p), &(_, q))| [(point_stage(d), p), ("pooled", q)]);
        [
            ("mesh", self.mesh),
            ("laplacian", self.laplacian),
            ("eigen", self.eigen),
        ]
        .into_iter()
        .chain(pairs)
    }
}

/// The keys of one shape's chain, derived without I/O.
pub fn shape_keys(db: &dyn Db, settings: Settings, shape: ShapeInput) -> ShapeKeys {
    let mesh = mesh_key(db, settings, shape);
    let laplacian = laplacian_key_of(db, settings, shape, mesh);
    let eigen = eigen_key_of(db, settings, laplacian);
    let mut point = Vec::new();
    let mut pooled = Vec::new();
    for &d in settings.descriptors(db) {
        let p = point_key_of(db, settings, d, eigen);
        point.push((d, p));
        pooled.push((d, pooled_key_of(d, p, laplacian)));
    }
    ShapeKeys {
        mesh,
        laplacian,
        eigen,
        point,
        pooled,
    }
}

/// Which artifacts of a shape's chain this build computed, one bit per entry of
/// [`ShapeKeys::artifacts`] (at most 3 + 2·3 of them).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Computed(pub u16);

impl Computed {
    pub fn has(self, i: usize) -> bool {
        self.0 & (1 << i) != 0
    }
}

/// Makes sure every artifact of one shape's chain is stored, computing the missing ones in
/// dataflow order (an artifact's compute loads its inputs, recomputing a corrupt one).
/// Returns what was computed for this shape; the build log keeps no per-shape keys.
/// Which part of a shape's chain [`ensure_shape`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChainPart {
    All,
    /// The scale-free stages (mesh, laplacian, eigen): what a build with
    /// `dataset.scale = "auto"` needs of every shape before the factor is known.
    Spectral,
    /// Point descriptors and pooling (their inputs are loaded, recomputed if missing).
    Descriptors,
}

pub fn ensure_shape(
    db: &dyn Db,
    settings: Settings,
    shape: ShapeInput,
    part: ChainPart,
) -> Result<Computed, StageError> {
    let keys = shape_keys(db, settings, shape);
    let chain = || -> Result<(), StageError> {
        if part != ChainPart::Descriptors {
            ensure(db, "mesh", keys.mesh, || compute_mesh(db, settings, shape))?;
            ensure(db, "laplacian", keys.laplacian, || {
                compute_laplacian(db, settings, shape)
            })?;
            ensure(db, "eigen", keys.eigen, || {
                compute_eigen(db, settings, shape)
            })?;
        }
        if part == ChainPart::Spectral {
            return Ok(());
        }
        for (&(d, point), &(_, pooled)) in keys.point.iter().zip(&keys.pooled) {
            match settings.points(db) {
                PointStore::F64 => {
                    ensure(db, point_stage(d), point, || {
                        compute_point(db, settings, shape, d)
                    })?;
                }
                // Made only when the pooled artifact is (by `load_point`, inside its
                // compute); an existing pooled artifact needs no point descriptors.
                PointStore::None => db.ctx().observer.stage_progress(point_stage(d)),
                PointStore::F32 => {
                    let f32_key = point_f32_key(point);
                    if !db.ctx().dry_run && !db.ctx().store.contains(point_stage(d), &f32_key) {
                        load_point(db, settings, shape, d)?;
                        if !db.ctx().store.contains(point_stage(d), &f32_key) {
                            // Loaded from an f64 artifact: round that.
                            let v = load_point(db, settings, shape, d)?;
                            store_point_f32(db, point_stage(d), point, &v)?;
                        }
                    }
                    db.ctx().observer.stage_progress(point_stage(d));
                }
            }
            ensure(db, "pooled", pooled, || {
                compute_pooled(db, settings, shape, d)
            })?;
        }
        Ok(())
    };
    let result = chain();
    // Taken also on failure, so that the log does not grow with failing shapes.
    let computed = Computed(db.ctx().log.take_computed(keys.artifacts()));
    result.map(|()| computed)
}

/// The first non-zero eigenvalue of a shape in file units (`None` if all its values are ≈ 0
/// or it fails). Loads the eigen artifact, recomputing a corrupt one, so that the factor
/// [`auto_scale`] derives never depends on the state of the cache; a dry run (gc) computes
/// nothing and reads what is stored.
pub fn stored_first_nonzero(db: &dyn Db, settings: Settings, shape: ShapeInput) -> Option<f64> {
    if db.ctx().dry_run {
        let key = eigen_key(db, settings, shape);
        return match db.ctx().store.get::<StoredEigen>("eigen", &key) {
            Ok(Some(e)) => e.first_nonzero(),
            _ => None,
        };
    }
    load_eigen(db, settings, shape).ok()?.first_nonzero()
}

pub fn auto_scale_key(db: &dyn Db, settings: Settings, shapes: &[ShapeInput]) -> Key {
    let eigen: Vec<Key> = shapes.iter().map(|&s| eigen_key(db, settings, s)).collect();
    let c = settings.sihks(db);
    Key::derive("scale", version::SCALE, &(c.alpha, c.t[0], c.t[1]), &eigen)
}

/// `dataset.scale = "auto"`: s = √(median λ₁ · α^((τ₀+τ₁)/2)) over the shapes' first non-zero
/// eigenvalues λ₁ in file units, where α^τ₀ … α^τ₁ are the siHKS times (`descriptors.sihks`).
/// Scaling by s gives λ₁/s², so the median shape's slowest mode e^{−λ₁t} decays at the
/// geometric centre of the window: siHKS then sees the whole decay of the spectrum (at
/// PAPER.md's window 2¹…2²⁰ the centre is 2^10.5 ≈ 1448; a 1.7 m human, λ₁ ≈ 2.4 m⁻², gets
/// s ≈ 59, against the hand-picked 50–100 of `pipelines/humans.toml` and the issue's
/// measurements). One factor for the dataset keeps relative sizes, which the descriptors
/// compare. `None` when no shape has a non-zero eigenvalue.
pub fn auto_scale(first_nonzero: &[f64], sihks: &SihksCfg) -> Option<f64> {
    let mut l: Vec<f64> = first_nonzero
        .iter()
        .copied()
        .filter(|x| x.is_finite() && *x > 0.0)
        .collect();
    if l.is_empty() {
        return None;
    }
    l.sort_by(f64::total_cmp);
    let m = l.len();
    let median = if m % 2 == 1 {
        l[m / 2]
    } else {
        0.5 * (l[m / 2 - 1] + l[m / 2])
    };
    let centre = sihks.alpha.powf(0.5 * (sihks.t[0] + sihks.t[1]));
    Some((median * centre).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stretched icosphere: a spectrum without the sphere's multiplicities.
    fn ellipsoid() -> Mesh {
        let mut m = crate::procedural::primitives::icosphere(3);
        for v in &mut m.vertices {
            *v = [v[0] * 1.5, v[1], v[2] * 0.6];
        }
        m
    }

    #[test]
    fn stored_pairs_are_scale_free_and_exact_under_scaling() {
        let m = ellipsoid();
        let params = spectral::EigenParams::new(12);
        let lap = spectral::cotangent_laplacian(&m).unwrap();
        let (unit, area) = unit_area_eigenpairs(&lap, &params).unwrap();
        let stored = StoredEigen::from_pairs(&unit, area);
        for s in [0.01, 1.0, 53.7] {
            let mut scaled = m.clone();
            mesh::repair::scale(&mut scaled, s);
            let direct = spectral::smallest_eigenpairs(
                &spectral::cotangent_laplacian(&scaled).unwrap(),
                &params,
            )
            .unwrap();
            let (values, vectors) = stored.at_scale(s);
            for (a, b) in values.iter().zip(&direct.values).skip(1) {
                assert!((a - b).abs() <= 1e-8 * b, "scale {s}: {a} vs {b}");
            }
            // Mass-normalised vectors: φ_s = φ₁/(s√area), up to sign (f32 storage: 1e-6).
            let n = m.vertices.len();
            for j in [1, 5] {
                let (x, y) = (
                    &vectors[j * n..(j + 1) * n],
                    &direct.vectors[j * n..(j + 1) * n],
                );
                let sign = if x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
                    -1.0
                } else {
                    1.0
                };
                let top = y.iter().fold(0.0f64, |t, v| t.max(v.abs()));
                for (a, b) in x.iter().zip(y) {
                    assert!((sign * a - b).abs() <= 1e-5 * top, "scale {s}, pair {j}");
                }
            }
        }
        // The first non-zero eigenvalue in file units is the direct one at scale 1.
        let direct = spectral::smallest_eigenpairs(&lap, &params).unwrap();
        let l1 = stored.first_nonzero().unwrap();
        assert!((l1 - direct.values[1]).abs() <= 1e-8 * l1);
    }

    #[test]
    fn auto_scale_centres_the_median_first_eigenvalue_in_the_window() {
        let sihks = SihksCfg::default(); // α = 2, τ from 1 to 20: centre 2^10.5
        let centre = 2f64.powf(10.5);
        let s = auto_scale(&[4.0, 1.0, 2.0], &sihks).unwrap();
        assert!((s - (2.0 * centre).sqrt()).abs() < 1e-12 * s);
        // Even count: the mean of the middle two; zeros and NaN are ignored.
        let s = auto_scale(&[1.0, 3.0, 0.0, f64::NAN, 100.0, 2.0], &sihks).unwrap();
        assert!((s - (2.5 * centre).sqrt()).abs() < 1e-12 * s);
        assert_eq!(auto_scale(&[0.0], &sihks), None);
        // After scaling by s, the median λ₁ times the window centre is 1.
        let l = [2.4, 2.1, 2.9];
        let s = auto_scale(&l, &sihks).unwrap();
        assert!((2.4 / (s * s) * centre - 1.0).abs() < 1e-12);
    }
}
