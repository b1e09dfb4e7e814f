//! The CPU a run computes on, as far as its results depend on it.
//!
//! A network's arithmetic is not the same on every CPU: libtorch (oneDNN)
//! picks its kernels by the instruction set — AVX2, AVX-512, AVX-512-BF16,
//! AMX — and their sums round differently in the last bits, and only
//! bfloat16 hardware makes mixed-precision training fast. Two crates ask
//! the same question of `/proc/cpuinfo`: the trainer (which numeric format
//! is fastest here) and the benchmark runner (which machines drove into a
//! results folder). One parser answers both, in this crate below them, so
//! that they cannot disagree about the machine.

/// The instruction-set extensions, as `/proc/cpuinfo` names them, that
/// change which kernels a network runs with (in this order in the line).
pub const KERNEL_ISA: [&str; 6] = [
    "avx2",
    "fma",
    "avx512f",
    "avx512_vnni",
    "avx512_bf16",
    "amx_bf16",
];

/// What a run knows of its machine: enough to tell apart CPUs whose
/// network kernels may round differently.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Machine {
    /// The CPU's model name, or the architecture where none is listed.
    pub cpu: String,
    /// `cpu family` and `model` where listed: virtual machines name
    /// different generations of one vendor's CPUs alike ("AMD EPYC").
    pub family_model: Option<(String, String)>,
    /// Logical cores this process may use.
    pub cores: usize,
    /// Which of [`KERNEL_ISA`] the CPU lists.
    pub isa: Vec<&'static str>,
}

impl Machine {
    /// This machine (Linux: from `/proc/cpuinfo`; elsewhere the
    /// architecture's name only).
    pub fn this() -> Self {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let text = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        Self::from_cpuinfo(&text, cores)
    }

    /// The machine a `/proc/cpuinfo` text describes (its first processor;
    /// an empty or foreign text gives the architecture's name).
    pub fn from_cpuinfo(text: &str, cores: usize) -> Self {
        let field = |name: &str| {
            text.lines().find_map(|l| {
                let (key, value) = l.split_once(':')?;
                (key.trim() == name).then(|| value.trim().to_string())
            })
        };
        let flags = field("flags").unwrap_or_default();
        let listed: Vec<&str> = flags.split_whitespace().collect();
        Self {
            cpu: field("model name").unwrap_or_else(|| std::env::consts::ARCH.to_string()),
            family_model: field("cpu family").zip(field("model")),
            cores,
            isa: KERNEL_ISA
                .into_iter()
                .filter(|f| listed.contains(f))
                .collect(),
        }
    }

    /// Whether the CPU computes in bfloat16 at speed (AMX or
    /// AVX-512-BF16): without that hardware oneDNN has no fast bfloat16
    /// kernels, and mixed precision is slower than fp32.
    pub fn has_fast_bf16(&self) -> bool {
        self.isa
            .iter()
            .any(|f| *f == "amx_bf16" || *f == "avx512_bf16")
    }
}

impl std::fmt::Display for Machine {
    /// One line: `AMD EPYC (family 25, model 17), 2 cores, avx2 fma avx512f`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.cpu)?;
        if let Some((family, model)) = &self.family_model {
            write!(f, " (family {family}, model {model})")?;
        }
        write!(f, ", {} cores", self.cores)?;
        if self.isa.is_empty() {
            write!(f, ", none of {}", KERNEL_ISA.join(" "))
        } else {
            write!(f, ", {}", self.isa.join(" "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ZEN4: &str = "processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 25\n\
        model\t\t: 17\nmodel name\t: AMD EPYC\nflags\t\t: fpu sse avx2 fma avx512f \
        avx512_bf16 avx512_vnni\n\nprocessor\t: 1\nmodel name\t: AMD EPYC\n";

    #[test]
    fn cpuinfo_gives_the_model_and_the_kernel_extensions_in_a_fixed_order() {
        let m = Machine::from_cpuinfo(ZEN4, 2);
        assert_eq!(
            m.to_string(),
            "AMD EPYC (family 25, model 17), 2 cores, avx2 fma avx512f avx512_vnni avx512_bf16"
        );
    }

    #[test]
    fn a_machine_without_cpuinfo_is_named_by_its_architecture() {
        let m = Machine::from_cpuinfo("", 4);
        assert_eq!(m.cpu, std::env::consts::ARCH);
        assert!(
            m.to_string()
                .ends_with("4 cores, none of avx2 fma avx512f avx512_vnni avx512_bf16 amx_bf16")
        );
    }

    #[test]
    fn bfloat16_hardware_is_read_from_the_flags_line_only() {
        let amd = "model name\t: AMD EPYC\nflags\t\t: fpu sse2 avx avx2 fma\n";
        let xeon = "flags\t\t: avx512f avx512_bf16 amx_tile amx_bf16\n";
        let only_elsewhere = "bugs\t\t: amx_bf16\nflags\t\t: avx2\n";
        let fast = |text| Machine::from_cpuinfo(text, 2).has_fast_bf16();
        assert!(!fast(amd));
        assert!(fast(xeon));
        assert!(fast(ZEN4));
        assert!(!fast(only_elsewhere));
        assert!(!fast("flags : avx512_bf16x\n"));
        assert!(!fast(""));
    }
}
