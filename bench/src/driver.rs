//! Which driver a benchmark runs: `expert`, or a trained run directory
//! (`squeeze:PATH`, `mimic:PATH`, `sam-nm:PATH`, or `net:PATH` for any run
//! the agent crate can load).

use std::path::PathBuf;

use sim::driver::{BatchDriver, Driver, PerSlot};
use sim::expert::Expert;

/// A parsed `--driver` value.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DriverSpec {
    /// The rule-based expert (privileged).
    Expert,
    /// A trained network's run directory; `kind` is what the user called it.
    Network {
        /// `squeeze`, `mimic`, `sam-nm` or `net`.
        kind: String,
        /// Run directory (config.ron + best.ckpt).
        path: PathBuf,
    },
}

impl std::str::FromStr for DriverSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if s == "expert" {
            return Ok(Self::Expert);
        }
        match s.split_once(':') {
            Some((kind @ ("squeeze" | "mimic" | "sam-nm" | "net"), path)) if !path.is_empty() => {
                Ok(Self::Network {
                    kind: kind.to_string(),
                    path: PathBuf::from(path),
                })
            }
            _ => Err(format!(
                "unknown driver '{s}': expected expert, squeeze:RUN_DIR, mimic:RUN_DIR, sam-nm:RUN_DIR or net:RUN_DIR"
            )),
        }
    }
}

impl DriverSpec {
    /// The name results are filed under: `expert`, or `<kind>-<run dir name>`.
    pub fn name(&self) -> String {
        match self {
            Self::Expert => "expert".into(),
            Self::Network { kind, path } => {
                let dir = path
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "run".into());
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
                format!("{kind}-{clean}")
            }
        }
    }

    /// Checks a network driver's run before any episode starts, so a wrong
    /// path fails at once with its name.
    pub fn check(&self) -> Result<(), String> {
        if let Self::Network { kind, path } = self {
            let run = agent::train::RunDir(path.clone());
            let cfg = run.read_config().map_err(|e| e.to_string())?;
            let arch_ok = match kind.as_str() {
                "squeeze" => cfg.net == agent::train::NetKind::Squeeze,
                "mimic" | "sam-nm" => cfg.net != agent::train::NetKind::Squeeze,
                _ => true,
            };
            if !arch_ok {
                return Err(format!(
                    "{}: this run trained {:?}, not {kind}",
                    path.display(),
                    cfg.net
                ));
            }
            if !run.best().exists() && !run.last().exists() {
                return Err(format!(
                    "{}: no checkpoint (best.ckpt or last.ckpt)",
                    path.display()
                ));
            }
        }
        Ok(())
    }

    /// A fresh driver; networks run on the CPU with `threads` libtorch threads.
    pub fn build(&self, threads: i32) -> Result<Box<dyn Driver>, String> {
        match self {
            Self::Expert => Ok(Box::new(Expert::default())),
            Self::Network { path, .. } => agent::policy::Policy::load_for_driving(path, threads)
                .map(|p| Box::new(p) as Box<dyn Driver>)
                .map_err(|e| e.to_string()),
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
            Self::Network { path, .. } => agent::policy::Policy::load_for_driving(path, threads)
                .map(|p| if bf16 { p.into_bf16() } else { p })
                .map(|p| Box::new(p) as Box<dyn BatchDriver>)
                .map_err(|e| e.to_string()),
        }
    }

    /// Whether this is a trained network (which the benchmark drives in
    /// lockstep batches by default).
    pub fn is_network(&self) -> bool {
        matches!(self, Self::Network { .. })
    }
}
