//! Shard `I` of `N` of a long run, for runs spread over many machines or
//! a cluster's array jobs: shard `I` does the items (benchmark episodes in
//! plan order, collected episodes by number) at positions `I`, `I + N`,
//! `I + 2N`, … Every item is reproducible on its own (its seed depends on
//! its key or number only), so the shards' outputs together are the
//! items an unsharded run makes, each byte for byte. The index can come
//! from the scheduler (`--shard env`: Slurm arrays, Kubernetes Indexed
//! Jobs).

/// Shard `index` (0-based) of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// Which, 0..count.
    pub index: usize,
    /// Of how many.
    pub count: usize,
}

impl Shard {
    /// `I/N`, 0 ≤ I < N; or `env`: Slurm's array task (`SLURM_ARRAY_TASK_ID`
    /// of `SLURM_ARRAY_TASK_COUNT`, with `SLURM_ARRAY_TASK_MIN` as the
    /// first id), or a Kubernetes Indexed Job's `JOB_COMPLETION_INDEX` of
    /// `SAMDRIVE_SHARDS`.
    pub fn parse(s: &str) -> Result<Self, String> {
        if s == "env" {
            return Self::from_env(&|k| std::env::var(k).ok());
        }
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("'{s}': expected I/N (e.g. 0/4) or env"))?;
        let index = i
            .trim()
            .parse()
            .map_err(|_| format!("'{s}': the shard index '{i}' is not a number"))?;
        let count = n
            .trim()
            .parse()
            .map_err(|_| format!("'{s}': the shard count '{n}' is not a number"))?;
        Self::new(index, count).map_err(|e| format!("'{s}': {e}"))
    }

    /// Checked: `count` ≥ 1 and `index` < `count`.
    pub fn new(index: usize, count: usize) -> Result<Self, String> {
        if count == 0 {
            return Err("a run has at least one shard".into());
        }
        if index >= count {
            return Err(format!(
                "shard {index} of {count} does not exist (shards are 0..{count})"
            ));
        }
        Ok(Self { index, count })
    }

    /// From a scheduler's environment, read through `var`.
    pub fn from_env(var: &dyn Fn(&str) -> Option<String>) -> Result<Self, String> {
        let num = |k: &str| -> Result<Option<usize>, String> {
            var(k)
                .map(|v| {
                    v.trim()
                        .parse()
                        .map_err(|_| format!("{k}='{v}' is not a number"))
                })
                .transpose()
        };
        if let (Some(id), Some(count)) =
            (num("SLURM_ARRAY_TASK_ID")?, num("SLURM_ARRAY_TASK_COUNT")?)
        {
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let index = id.checked_sub(min).ok_or_else(|| {
                format!("SLURM_ARRAY_TASK_ID {id} is below SLURM_ARRAY_TASK_MIN {min}")
            })?;
            return Self::new(index, count);
        }
        if let Some(index) = num("JOB_COMPLETION_INDEX")? {
            let count = num("SAMDRIVE_SHARDS")?.ok_or(
                "JOB_COMPLETION_INDEX is set but SAMDRIVE_SHARDS (the Job's completions) is not",
            )?;
            return Self::new(index, count);
        }
        Err("--shard env: neither SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT nor JOB_COMPLETION_INDEX/SAMDRIVE_SHARDS is set".into())
    }

    /// This shard's part of `plan`: the items at positions `index`,
    /// `index + count`, `index + 2·count`, …
    pub fn of<T>(self, plan: Vec<T>) -> Vec<T> {
        plan.into_iter()
            .enumerate()
            .filter(|(p, _)| self.owns(*p as u64))
            .map(|(_, s)| s)
            .collect()
    }

    /// Whether position (or episode number) `k` is this shard's.
    pub fn owns(self, k: u64) -> bool {
        k % self.count as u64 == self.index as u64
    }

    /// The `j`-th position of this shard: `index + j·count`.
    pub fn nth(self, j: u64) -> u64 {
        self.index as u64 + j * self.count as u64
    }

    /// Its results file's name (the benchmarks').
    pub fn file_name(self) -> String {
        format!("episodes.{}.jsonl", self.tag())
    }

    /// `shard-I-of-N`: what names this shard's files.
    pub fn tag(self) -> String {
        format!("shard-{}-of-{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shard_owns_every_nth_item() {
        let s = Shard::new(1, 3).unwrap();
        assert_eq!(s.of((0..8).collect()), vec![1, 4, 7]);
        assert!(s.owns(7) && !s.owns(8));
        assert_eq!(s.nth(2), 7);
        assert_eq!(s.tag(), "shard-1-of-3");
    }

    #[test]
    fn parses_i_of_n_and_names_what_is_wrong() {
        assert_eq!(Shard::parse("2/4"), Ok(Shard { index: 2, count: 4 }));
        assert!(Shard::parse("4/4").unwrap_err().contains("does not exist"));
        assert!(Shard::parse("0/0").unwrap_err().contains("at least one"));
        assert!(
            Shard::parse("a/4")
                .unwrap_err()
                .contains("'a' is not a number")
        );
        assert!(Shard::parse("3").unwrap_err().contains("expected I/N"));
    }

    #[test]
    fn reads_slurm_and_kubernetes_indices() {
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| {
                pairs
                    .iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| v.to_string())
            }
        };
        let slurm = env(&[
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "3"),
        ]);
        assert_eq!(Shard::from_env(&slurm), Ok(Shard { index: 2, count: 4 }));
        let k8s = env(&[("JOB_COMPLETION_INDEX", "1"), ("SAMDRIVE_SHARDS", "3")]);
        assert_eq!(Shard::from_env(&k8s), Ok(Shard { index: 1, count: 3 }));
        let half = env(&[("JOB_COMPLETION_INDEX", "1")]);
        assert!(
            Shard::from_env(&half)
                .unwrap_err()
                .contains("SAMDRIVE_SHARDS")
        );
        assert!(Shard::from_env(&env(&[])).is_err());
    }
}
