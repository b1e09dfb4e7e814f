//! Which driver a benchmark runs: `expert`, or a trained run directory
//! (`squeeze:PATH`, `mimic:PATH`, `sam-nm:PATH`, `cilrs:PATH`, `control-mimic:PATH`, `res-nm:PATH`, `multi-task:PATH`, or `net:PATH` for any run
//! the agent crate can load), optionally with the checkpoint to drive
//! (`squeeze:PATH@best`; the default is where early stopping fired, as in
//! the original).

use std::path::PathBuf;

use agent::train::Pick;
use sim::driver::{BatchDriver, Driver, PerSlot};
use sim::expert::Expert;

/// A parsed `--driver` value.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DriverSpec {
    /// The rule-based expert (privileged).
    Expert,
    /// A trained network's run directory; `kind` is what the user called it.
    Network {
        /// `squeeze`, `mimic`, `sam-nm`, `cilrs`, `control-mimic`, `res-nm`, `multi-task` or `net`.
        kind: String,
        /// Run directory (config.ron and its checkpoints).
        path: PathBuf,
        /// Which checkpoint drives.
        pick: Pick,
        /// The name results are filed under, for a shipped network.
        shipped: Option<String>,
        /// Two-stage: the perception run whose estimates the squeeze run in
        /// `path` drives from.
        perception: Option<PathBuf>,
    },
}

/// The shipped networks the benchmark drives by name: (name, kind, folder
/// under `models/`).
pub const SHIPPED: [(&str, &str, &str); 5] = [
    ("squeeze", "squeeze", "squeeze-cpu"),
    ("sam", "mimic", "sam-cpu"),
    ("sam-nm", "sam-nm", "sam-nm-cpu"),
    ("cilrs", "cilrs", "cilrs-cpu"),
    ("res-nm", "res-nm", "res-nm-cpu"),
];

impl std::str::FromStr for DriverSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if s == "expert" {
            return Ok(Self::Expert);
        }
        if let Some((name, kind, folder)) = SHIPPED.iter().find(|x| x.0 == s) {
            return Ok(Self::Network {
                kind: kind.to_string(),
                path: agent::ship::shipped_dir(folder),
                pick: Pick::Stale,
                shipped: Some(name.to_string()),
                perception: None,
            });
        }
        if let Some(rest) = s.strip_prefix("two-stage:") {
            let (runs, pick) = split_pick(rest)?;
            let Some((perception, squeeze)) = runs
                .split_once('+')
                .filter(|(a, b)| !a.is_empty() && !b.is_empty())
            else {
                return Err(format!(
                    "'{s}': two-stage:PERCEPTION_RUN+SQUEEZE_RUN (optionally @stale, @best or @last)"
                ));
            };
            return Ok(Self::Network {
                kind: "two-stage".into(),
                path: PathBuf::from(squeeze),
                pick,
                shipped: None,
                perception: Some(PathBuf::from(perception)),
            });
        }
        match s.split_once(':') {
            Some((
                kind @ ("squeeze" | "mimic" | "sam-nm" | "cilrs" | "control-mimic" | "res-nm"
                | "multi-task" | "net"),
                rest,
            )) if !rest.is_empty() => {
                let (path, pick) = split_pick(rest)?;
                Ok(Self::Network {
                    kind: kind.to_string(),
                    path: PathBuf::from(path),
                    pick,
                    shipped: None,
                    perception: None,
                })
            }
            _ => Err(format!(
                "unknown driver '{s}': expected expert, a shipped network (squeeze, sam, sam-nm, cilrs, res-nm), squeeze:RUN_DIR, mimic:RUN_DIR, sam-nm:RUN_DIR, cilrs:RUN_DIR, control-mimic:RUN_DIR, res-nm:RUN_DIR, multi-task:RUN_DIR, two-stage:PERCEPTION_RUN+SQUEEZE_RUN or net:RUN_DIR (optionally @stale, @best or @last)"
            )),
        }
    }
}

/// `<checkpoint file> <bytes> crc <crc> config crc <crc>` of the run in
/// `dir` for the checkpoint `pick` resolves to.
fn run_identity(dir: &std::path::Path, pick: Pick) -> Result<String, String> {
    let run = agent::train::RunDir(dir.to_path_buf());
    let ckpt = run
        .checkpoint(pick)
        .ok_or_else(|| format!("{}: no checkpoint", dir.display()))?;
    let read = |p: &std::path::Path| std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()));
    let weights = read(&ckpt)?;
    let config = read(&run.config())?;
    Ok(format!(
        "{} {} crc {:08x} config crc {:08x}",
        ckpt.file_name().unwrap_or_default().to_string_lossy(),
        weights.len(),
        crc32fast::hash(&weights),
        crc32fast::hash(&config)
    ))
}

/// `RUN@best` → (`RUN`, best); no suffix: where early stopping fired.
fn split_pick(rest: &str) -> Result<(&str, Pick), String> {
    match rest.rsplit_once('@') {
        Some((r, k)) if !r.is_empty() => Ok((r, k.parse::<Pick>()?)),
        _ => Ok((rest, Pick::Stale)),
    }
}

impl DriverSpec {
    /// The name results are filed under: `expert`, or `<kind>-<run dir
    /// name>` (with `-best` / `-last` for those checkpoints).
    pub fn name(&self) -> String {
        match self {
            Self::Expert => "expert".into(),
            Self::Network {
                shipped: Some(name),
                ..
            } => name.clone(),
            Self::Network {
                kind,
                path,
                pick,
                perception,
                ..
            } => {
                let base = |p: &PathBuf| {
                    p.file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_else(|| "run".into())
                };
                let dir = match perception {
                    Some(p) => format!("{}-{}", base(p), base(path)),
                    None => base(path),
                };
                let clean: String = dir
                    .chars()
                    .map(|c| {
                        if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                            c
                        } else {
                            '_'
                        }
                    })
                    .collect();
                match pick {
                    Pick::Stale => format!("{kind}-{clean}"),
                    other => format!("{kind}-{clean}-{other}"),
                }
            }
        }
    }

    /// Checks a network driver's run before any episode starts, so a wrong
    /// path fails at once with its name.
    pub fn check(&self) -> Result<(), String> {
        if let Self::Network {
            kind,
            path,
            pick,
            shipped,
            perception,
        } = self
        {
            if let Some(p) = perception {
                let cfg = agent::train::RunDir(p.clone())
                    .read_config()
                    .map_err(|e| e.to_string())?;
                if cfg.net != agent::train::NetKind::Perception {
                    return Err(format!(
                        "{}: this run trained {:?}, not a perception network",
                        p.display(),
                        cfg.net
                    ));
                }
            }
            if let Some(name) = shipped
                && !path.join("config.ron").exists()
            {
                // SAM's three are the paper's and scripts/reproduce's; the
                // other methods are scripts/compare's.
                let how = match name.as_str() {
                    "squeeze" | "sam" | "sam-nm" => "scripts/reproduce trains it".to_string(),
                    _ => format!(
                        "scripts/compare {name} trains it and `agent ship runs/{name}-s13 --out {}` ships it",
                        path.display()
                    ),
                };
                return Err(format!(
                    "the shipped network '{name}' is not in this checkout ({} is missing); \
                     {how}, or drive your own run with {kind}:RUN_DIR",
                    path.display()
                ));
            }
            let run = agent::train::RunDir(path.clone());
            let cfg = run.read_config().map_err(|e| e.to_string())?;
            let arch_ok = match kind.as_str() {
                "squeeze" => cfg.net == agent::train::NetKind::Squeeze,
                "mimic" | "sam-nm" => cfg.net.arch() == agent::model::Arch::Mimic,
                "cilrs" => cfg.net == agent::train::NetKind::Cilrs,
                "control-mimic" => cfg.net == agent::train::NetKind::ControlMimic,
                "res-nm" => cfg.net == agent::train::NetKind::ResNm,
                "multi-task" => cfg.net == agent::train::NetKind::MultiTask,
                "two-stage" => cfg.net == agent::train::NetKind::Squeeze,
                _ => true,
            };
            if !arch_ok {
                return Err(format!(
                    "{}: this run trained {:?}, not {kind}",
                    path.display(),
                    cfg.net
                ));
            }
            if run.checkpoint(*pick).is_none() {
                return Err(format!(
                    "{}: no checkpoint (stale.ckpt, best.ckpt or last.ckpt)",
                    path.display()
                ));
            }
        }
        Ok(())
    }

    /// What makes this driver this driver, in one line, for the results
    /// folder's `driver.txt` (`harness::identity`): `expert`, or the
    /// network's kind and, for its run (and a two-stage driver's perception
    /// run), the checkpoint that drives with its size and CRC-32 and the
    /// settings' CRC-32 — not the path, so a moved run is still itself.
    pub fn identity(&self) -> Result<String, String> {
        let Self::Network {
            kind,
            path,
            pick,
            perception,
            ..
        } = self
        else {
            return Ok("expert".into());
        };
        let mut line = kind.clone();
        for run in perception.iter().chain(std::iter::once(path)) {
            line.push(' ');
            line.push_str(&run_identity(run, *pick)?);
        }
        // A squeeze run trained on a perception run's estimates (two-stage-F,
        // efficient seg) drives from that run's weights too (`Policy::load`):
        // retraining it changes the driver though this run's files do not.
        let config = agent::train::RunDir(path.clone())
            .read_config()
            .map_err(|e| e.to_string())?;
        if let Some(p) = &config.perception {
            line.push_str(" perception ");
            line.push_str(&run_identity(p, agent::train::PERCEPTION_PICK)?);
        }
        Ok(line)
    }

    /// A fresh driver; networks run on the CPU with `threads` libtorch threads.
    pub fn build(&self, threads: i32) -> Result<Box<dyn Driver>, String> {
        match self {
            Self::Expert => Ok(Box::new(Expert::default())),
            Self::Network { .. } => self.policy(threads).map(|p| Box::new(p) as Box<dyn Driver>),
        }
    }

    /// A driver for `slots` lockstep slots: a network decides for all of
    /// them in one call on `threads` libtorch threads (in bfloat16 when
    /// `bf16`); the expert is one expert per slot.
    pub fn build_batched(
        &self,
        slots: usize,
        threads: i32,
        bf16: bool,
    ) -> Result<Box<dyn BatchDriver>, String> {
        match self {
            Self::Expert => Ok(Box::new(PerSlot::new(slots, Expert::default))),
            Self::Network { .. } => self
                .policy(threads)
                .map(|p| if bf16 { p.into_bf16() } else { p })
                .map(|p| Box::new(p) as Box<dyn BatchDriver>),
        }
    }

    /// The network's policy on `threads` libtorch threads (the expert has
    /// none).
    fn policy(&self, threads: i32) -> Result<agent::policy::Policy, String> {
        let Self::Network {
            path,
            pick,
            perception,
            ..
        } = self
        else {
            return Err("the expert is not a network".into());
        };
        match perception {
            None => agent::policy::Policy::load_for_driving(path, *pick, threads),
            Some(p) => agent::policy::Policy::two_stage_for_driving(p, path, *pick, threads),
        }
        .map_err(|e| e.to_string())
    }

    /// Whether this is a trained network (which the benchmark drives in
    /// lockstep batches by default).
    pub fn is_network(&self) -> bool {
        matches!(self, Self::Network { .. })
    }
}
