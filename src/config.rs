//! Scene JSON: serde types that mirror the file (unknown fields are refused), and the checks that
//! turn a parsed file into a `Scene` (src/scene/) or one clear sentence naming the JSON path.

use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A config problem: where in the JSON it is and what to do about it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: `{path}`: {message}")]
pub struct ConfigError {
    pub file: String,
    pub path: String,
    pub message: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneConfig {
    pub name: String,
    pub dt: f64,
    /// Accept a dt that resolves the shortest contact with fewer than 8 steps.
    #[serde(default)]
    pub allow_coarse_dt: bool,
    #[serde(default)]
    pub gravity: GravityConfig,
    /// A uniform field added to every free particle (m/s^2), e.g. a lab floor's g. Default none.
    #[serde(default)]
    pub external_acceleration: Option<[f64; 3]>,
    pub contact: ContactConfig,
    pub species: Vec<SpeciesConfig>,
    pub particles: ParticlesConfig,
    #[serde(default)]
    pub protocol: Vec<ProtocolStep>,
    #[serde(default)]
    pub output: OutputConfig,
    /// Contact-history slots per particle; 24 is enough for a 1:2 size ratio.
    #[serde(default = "default_slots")]
    pub max_contacts_per_particle: u32,
}

fn default_slots() -> u32 {
    24
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GravityConfig {
    #[serde(default = "yes")]
    pub enabled: bool,
    #[serde(rename = "G", default = "default_g")]
    pub g: f64,
    /// Evaluate gravity every `interval` steps and apply it as impulses (r-RESPA); 1 = every step.
    #[serde(default = "one_step")]
    pub interval: u64,
    /// Sum each body's gravity in `split` contiguous chunks of its scene (one GPU thread per
    /// chunk, to fill a large GPU with few scenes); the CPU sums the same chunks in the same
    /// order. 1 = one sum per body.
    #[serde(default = "one_chunk")]
    pub split: u32,
    /// Accepted error of each particle's gravitational acceleration, relative to the scene's rms
    /// gravitational acceleration at the last full evaluation; 0 = the exact sum every step.
    #[serde(default)]
    pub tolerance: f64,
    /// With a tolerance: the most steps between two full evaluations.
    #[serde(default = "default_max_interval")]
    pub max_interval: u64,
    /// With a tolerance: what is applied between evaluations, "constant" (the last evaluation)
    /// or "linear" (extrapolated from the last two).
    #[serde(default = "default_hold")]
    pub hold: String,
    /// With a tolerance: pairs closer than `near` x (r_i + r_j) at an evaluation are summed
    /// afresh every step and only the rest of the field is held; 0 (the default) holds it all.
    #[serde(default)]
    pub near: f64,
    /// "direct" (the exact sum), "tree" (Barnes-Hut with `theta` and `order`) or "auto" (the
    /// tree from the measured crossover N up).
    #[serde(default = "default_method")]
    pub method: String,
    /// The tree's opening angle; absent: chosen by `tolerance` where the scene has one, else 0.5.
    #[serde(default)]
    pub theta: Option<f64>,
    /// The tree cells' multipoles: "quadrupole" or "monopole".
    #[serde(default = "default_order")]
    pub order: String,
}

impl Default for GravityConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            g: default_g(),
            interval: 1,
            split: 1,
            tolerance: 0.0,
            max_interval: default_max_interval(),
            hold: default_hold(),
            near: 0.0,
            method: default_method(),
            theta: None,
            order: default_order(),
        }
    }
}

fn yes() -> bool {
    true
}
fn one_step() -> u64 {
    1
}
fn one_chunk() -> u32 {
    1
}
fn default_method() -> String {
    "direct".into()
}
fn default_order() -> String {
    "quadrupole".into()
}
fn default_hold() -> String {
    "constant".into()
}
fn default_max_interval() -> u64 {
    1000
}
fn default_g() -> f64 {
    6.674e-11
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactConfig {
    /// Off: particles pass through each other (gravity-only tests).
    #[serde(default = "yes")]
    pub enabled: bool,
    #[serde(default)]
    pub k_n: f64,
    #[serde(default = "two_sevenths")]
    pub k_t_over_k_n: f64,
    #[serde(default = "default_eps")]
    pub eps_n: f64,
    #[serde(default = "default_eps")]
    pub eps_t: f64,
    #[serde(default)]
    pub mu_s: f64,
    #[serde(default)]
    pub mu_r: f64,
    #[serde(default)]
    pub mu_t: f64,
    #[serde(default = "default_rolling")]
    pub rolling_model: String,
    #[serde(default = "default_beta")]
    pub beta: f64,
    /// Tensile strength of the bond between touching grains (Pa); 0: cohesionless.
    #[serde(default)]
    pub cohesion: f64,
    /// Verlet skin (m): contact candidates are listed within contact distance + skin and the
    /// grid is rebuilt only when a particle has moved half a skin. Exact (the same bits as
    /// rebuilding every step). Default: a tenth of the smallest radius; 0 rebuilds every step.
    #[serde(default)]
    pub skin: Option<f64>,
}

fn two_sevenths() -> f64 {
    2.0 / 7.0
}
fn default_eps() -> f64 {
    1.0
}
fn default_rolling() -> String {
    "constant_torque".into()
}
fn default_beta() -> f64 {
    0.5
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeciesConfig {
    pub name: String,
    /// How many a generator makes; ignored by `list` and `file`.
    #[serde(default)]
    pub count: u32,
    pub radius: f64,
    pub density: f64,
    /// Contact-history slots of each particle of this species; absent: the scene's
    /// `max_contacts_per_particle`. A large sphere among small ones needs more than they do.
    #[serde(default)]
    pub max_contacts: Option<u32>,
}

/// Exactly one of `generator`, `file`, `list`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesConfig {
    /// "random_cube" (needs `side`) or "random_ball" (needs `radius`).
    pub generator: Option<String>,
    pub side: Option<f64>,
    pub radius: Option<f64>,
    pub seed: Option<u64>,
    pub file: Option<String>,
    pub list: Option<Vec<ListEntry>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ListEntry {
    pub species: String,
    pub pos: [f64; 3],
    #[serde(default)]
    pub vel: [f64; 3],
    #[serde(default)]
    pub spin: [f64; 3],
    /// A fixed particle never moves and acts with infinite mass (walls, floors, anvils).
    #[serde(default)]
    pub fixed: bool,
}

#[derive(Debug, Clone, Deserialize, serde::Serialize, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ProtocolStep {
    Settle(SettleStep),
    Relax(RelaxStep),
    Shake(ShakeStep),
    SpinUp(SpinUpStep),
}

/// The v_max of each shake step of a protocol, in order.
pub fn shake_speeds(protocol: &[ProtocolStep]) -> impl Iterator<Item = f64> + '_ {
    protocol.iter().filter_map(|p| match p {
        ProtocolStep::Shake(sh) => Some(sh.v_max),
        ProtocolStep::Settle(_) | ProtocolStep::Relax(_) | ProtocolStep::SpinUp(_) => None,
    })
}

#[derive(Debug, Clone, Deserialize, serde::Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SettleStep {
    pub steps: u64,
}

/// A settle that drains kinetic energy: every `check_every` steps, a scene whose kinetic energy
/// is falling (the power of all forces on its particles is negative: it has passed a peak) is
/// stopped, every velocity and spin set to zero. Brings a formed pile to rest in far fewer
/// steps than its own damping would (docs/MODEL.md, "Relaxation").
#[derive(Debug, Clone, Deserialize, serde::Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RelaxStep {
    pub steps: u64,
    /// Absent: every 10 steps (or every step of a relax shorter than that).
    #[serde(default)]
    pub check_every: Option<u64>,
}

impl RelaxStep {
    pub fn check_every(&self) -> u64 {
        self.check_every.unwrap_or(self.steps.min(10))
    }
}

/// Raise the pile's spin about `axis` through its centre of mass to each period in turn, holding
/// each for `hold_steps` (docs/MODEL.md, "Spin-up").
#[derive(Debug, Clone, Deserialize, serde::Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SpinUpStep {
    /// The spin axis: a vector (any length; normalised), or "largest_inertia" for the pile's
    /// principal axis of largest moment of inertia, found anew at each target.
    #[serde(default = "z_axis")]
    pub axis: SpinAxis,
    /// Target spin periods (s), in order.
    pub periods: Vec<f64>,
    pub hold_steps: u64,
    /// Mass farther than this from the centre of mass counts as shed (m; series column
    /// `mass_beyond`).
    pub shed_radius: f64,
}

#[derive(Debug, Clone, Deserialize, serde::Serialize, PartialEq)]
#[serde(untagged)]
pub enum SpinAxis {
    Fixed([f64; 3]),
    /// Only "largest_inertia" (checked when the scene is resolved).
    Named(String),
}

fn z_axis() -> SpinAxis {
    SpinAxis::Fixed([0.0, 0.0, 1.0])
}

#[derive(Debug, Clone, Deserialize, serde::Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ShakeStep {
    /// Largest speed drawn (m/s); each particle gets a uniform speed in [0, v_max].
    pub v_max: f64,
    pub cycles: u64,
    pub settle_steps: u64,
    pub seed: u64,
}

#[derive(Debug, Clone, Deserialize, serde::Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutputConfig {
    #[serde(default = "default_sample")]
    pub sample_every: u64,
    #[serde(default)]
    pub snapshot_every: u64,
    #[serde(default)]
    pub checkpoint_every: u64,
    /// "csv" (default) or "npy" (NumPy structured array, the same columns).
    #[serde(default)]
    pub snapshot_format: SnapshotFormat,
}

/// How snapshots are written; the name is also the file's extension.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SnapshotFormat {
    #[default]
    Csv,
    Npy,
}

impl SnapshotFormat {
    pub fn extension(self) -> &'static str {
        match self {
            SnapshotFormat::Csv => "csv",
            SnapshotFormat::Npy => "npy",
        }
    }
}

fn default_sample() -> u64 {
    1000
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            sample_every: default_sample(),
            snapshot_every: 0,
            checkpoint_every: 0,
            snapshot_format: SnapshotFormat::Csv,
        }
    }
}

/// Parse JSON text; a syntax or type error names the JSON path where it happened.
pub fn parse_scene(text: &str, file: &str) -> Result<SceneConfig, ConfigError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| ConfigError {
        file: file.to_string(),
        path: display_path(&e.path().to_string()),
        message: format!(
            "{}; see README.md, section \"Scene JSON\", for the format",
            e.inner()
        ),
    })
}

fn display_path(p: &str) -> String {
    if p.is_empty() || p == "." {
        "(top level)".into()
    } else {
        p.to_string()
    }
}

/// Read and parse a scene file; relative particle files resolve against its folder.
pub fn load_scene_file(path: &Path) -> Result<(SceneConfig, PathBuf), ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
        file: path.display().to_string(),
        path: "(file)".into(),
        message: format!("cannot read the scene file ({e}); check the path"),
    })?;
    let cfg = parse_scene(&text, &path.display().to_string())?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    Ok((cfg, dir))
}

/// A campaign: several scene files run together as one ensemble, each optionally replicated
/// with other shake seeds.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignConfig {
    pub name: String,
    /// Scene files, relative to the campaign file.
    pub scenes: Vec<String>,
    /// Realisations per scene: replica r (from 0) adds r * 1_000_003 to every shake seed.
    #[serde(default = "one")]
    pub replicas: u32,
}

fn one() -> u32 {
    1
}

pub fn load_campaign_file(path: &Path) -> Result<CampaignConfig, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
        file: path.display().to_string(),
        path: "(file)".into(),
        message: format!("cannot read the campaign file ({e}); check the path"),
    })?;
    let de = &mut serde_json::Deserializer::from_str(&text);
    let cfg: CampaignConfig = serde_path_to_error::deserialize(de).map_err(|e| ConfigError {
        file: path.display().to_string(),
        path: display_path(&e.path().to_string()),
        message: format!(
            "{}; a campaign is {{ \"name\", \"scenes\": [files], \"replicas\" }}",
            e.inner()
        ),
    })?;
    let err = |p: &str, m: &str| ConfigError {
        file: path.display().to_string(),
        path: p.into(),
        message: m.into(),
    };
    if cfg.scenes.is_empty() {
        return Err(err("scenes", "the campaign lists no scene files"));
    }
    if cfg.replicas == 0 {
        return Err(err("replicas", "must be at least 1"));
    }
    Ok(cfg)
}
