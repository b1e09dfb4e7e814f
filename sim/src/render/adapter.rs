//! Which graphics adapter the camera opens. Vulkan first (a GPU's, else
//! Mesa's lavapipe on a CPU-only machine); OpenGL only on a real GPU or
//! when asked for. wgpu would otherwise fall back silently to Mesa's
//! software OpenGL where the Vulkan driver is missing: half the camera
//! speed, and two such renderers in one process crashed inside Mesa's
//! `swrast_dri.so` (a 2-worker benchmark lost its run). So a software GL
//! adapter is used only with `SAMDRIVE_GL=1`, and then one per process.

use std::sync::atomic::{AtomicBool, Ordering};

use super::RenderError;

/// The environment variable that allows Mesa's software OpenGL.
pub const ALLOW_GL_ENV: &str = "SAMDRIVE_GL";

/// What the choice looks at of an adapter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Candidate {
    /// Its backend.
    pub backend: wgpu::Backend,
    /// GPU or CPU.
    pub device_type: wgpu::DeviceType,
}

impl Candidate {
    /// Of an adapter's info.
    pub fn of(info: &wgpu::AdapterInfo) -> Self {
        Self {
            backend: info.backend,
            device_type: info.device_type,
        }
    }

    fn is_gpu(self) -> bool {
        matches!(
            self.device_type,
            wgpu::DeviceType::DiscreteGpu
                | wgpu::DeviceType::IntegratedGpu
                | wgpu::DeviceType::VirtualGpu
        )
    }

    /// Lower is better: Vulkan before GL, GPUs before software.
    fn rank(self) -> u8 {
        let device = match self.device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Cpu => 3,
            wgpu::DeviceType::Other => 4,
        };
        let backend = if self.backend == wgpu::Backend::Vulkan {
            0
        } else {
            10
        };
        backend + device
    }
}

/// The index of the adapter to open among `candidates`: the best Vulkan
/// one; else a GL one on a GPU; else software GL only when `allow_gl`.
pub fn choose(candidates: &[Candidate], allow_gl: bool) -> Result<usize, RenderError> {
    let usable = |c: &Candidate| match c.backend {
        wgpu::Backend::Vulkan => true,
        wgpu::Backend::Gl => c.is_gpu() || allow_gl,
        _ => false,
    };
    let best = candidates
        .iter()
        .enumerate()
        .filter(|(_, c)| usable(c))
        .min_by_key(|(_, c)| c.rank())
        .map(|(i, _)| i);
    match best {
        Some(i) => Ok(i),
        None if candidates.iter().any(|c| c.backend == wgpu::Backend::Gl) => {
            Err(RenderError::SoftwareGlOnly)
        }
        None => Err(RenderError::NoAdapter("no Vulkan or OpenGL adapter".into())),
    }
}

/// Whether the user allowed software GL (`SAMDRIVE_GL=1`).
pub fn gl_allowed() -> bool {
    std::env::var(ALLOW_GL_ENV).is_ok_and(|v| v == "1")
}

static SOFTWARE_GL_OPEN: AtomicBool = AtomicBool::new(false);

/// Claims the process's one software-GL renderer; an error when another
/// one is open.
pub fn claim_software_gl() -> Result<SoftwareGlClaim, RenderError> {
    if SOFTWARE_GL_OPEN.swap(true, Ordering::SeqCst) {
        return Err(RenderError::SecondSoftwareGl);
    }
    Ok(SoftwareGlClaim)
}

/// Held by the renderer that uses software GL; released when it drops.
#[derive(Debug)]
pub struct SoftwareGlClaim;

impl Drop for SoftwareGlClaim {
    fn drop(&mut self) {
        SOFTWARE_GL_OPEN.store(false, Ordering::SeqCst);
    }
}

/// Whether `c` is software GL (the case that needs a claim).
pub fn is_software_gl(c: Candidate) -> bool {
    c.backend == wgpu::Backend::Gl && !c.is_gpu()
}

#[cfg(test)]
mod tests {
    use super::*;
    use wgpu::{Backend, DeviceType};

    fn c(backend: Backend, device_type: DeviceType) -> Candidate {
        Candidate {
            backend,
            device_type,
        }
    }

    #[test]
    fn vulkan_comes_first_and_gpus_before_software() {
        let lavapipe = c(Backend::Vulkan, DeviceType::Cpu);
        let llvmpipe = c(Backend::Gl, DeviceType::Cpu);
        let gpu_gl = c(Backend::Gl, DeviceType::DiscreteGpu);
        let gpu_vk = c(Backend::Vulkan, DeviceType::DiscreteGpu);
        assert_eq!(choose(&[llvmpipe, lavapipe], false).unwrap(), 1);
        assert_eq!(choose(&[lavapipe, gpu_gl, gpu_vk], false).unwrap(), 2);
        assert_eq!(
            choose(&[llvmpipe, gpu_gl], false).unwrap(),
            1,
            "GL on a GPU is fine"
        );
        assert_eq!(
            choose(&[lavapipe, gpu_gl], true).unwrap(),
            0,
            "Vulkan even when GL is allowed"
        );
    }

    #[test]
    fn software_gl_only_when_asked_for_with_a_message_that_names_the_fix() {
        let llvmpipe = c(Backend::Gl, DeviceType::Cpu);
        let other = c(Backend::Gl, DeviceType::Other);
        let err = choose(&[llvmpipe, other], false).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("mesa-vulkan-drivers"), "{msg}");
        assert!(msg.contains("SAMDRIVE_GL=1"), "{msg}");
        assert_eq!(choose(&[llvmpipe], true).unwrap(), 0);
        assert!(matches!(choose(&[], false), Err(RenderError::NoAdapter(_))));
    }

    #[test]
    fn one_software_gl_renderer_per_process() {
        let first = claim_software_gl().unwrap();
        let msg = claim_software_gl().unwrap_err().to_string();
        assert!(msg.contains("--workers 1"), "{msg}");
        drop(first);
        let again = claim_software_gl();
        assert!(again.is_ok(), "released when the renderer drops");
    }
}
