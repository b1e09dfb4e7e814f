//! The camera's GPU programs: the shader module, the bind-group layout of
//! its uniforms and ground textures, and the four render pipelines (boxes,
//! ground, shadows, sky) with their vertex layouts, blending and
//! depth/stencil use. It is its own file because this is fixed-function
//! configuration, made once per renderer: kept out of
//! [`super::Renderer::new`] so the device set-up there stays readable.

use super::boxes::BoxInstance;
use super::{COLOR_FORMAT, DEPTH_FORMAT, SEG_FORMAT};

/// What the camera's pass draws with: made once by [`Pipelines::new`] and
/// read by the renderer every frame.
pub(super) struct Pipelines {
    /// Layout of the bind group: uniforms (0), ground texture (1), shade
    /// heights (2). The renderer builds one bind group per sun with it.
    pub(super) layout: wgpu::BindGroupLayout,
    /// The sky, drawn last behind everything.
    pub(super) sky: wgpu::RenderPipeline,
    /// The textured ground quad.
    pub(super) ground: wgpu::RenderPipeline,
    /// Instanced boxes (cube mesh × [`BoxInstance`]).
    pub(super) boxes: wgpu::RenderPipeline,
    /// Shadows of what moves, boxes flattened onto the ground along the
    /// sun: multiply the colour, once per pixel (the stencil).
    pub(super) shadows: wgpu::RenderPipeline,
}

/// How a pipeline uses depth and stencil.
struct DepthUse {
    write: bool,
    compare: wgpu::CompareFunction,
    stencil: wgpu::StencilState,
}

impl DepthUse {
    /// Depth use with no stencil.
    fn new(write: bool, compare: wgpu::CompareFunction) -> Self {
        Self {
            write,
            compare,
            stencil: Default::default(),
        }
    }
}

/// What every pipeline shares (the device, the one shader module and the
/// one pipeline layout), so each pipeline is made by one short call.
struct Maker<'a> {
    device: &'a wgpu::Device,
    layout: wgpu::PipelineLayout,
    shader: wgpu::ShaderModule,
}

impl Pipelines {
    /// Compiles the shader and makes the layout and the pipelines on `device`.
    pub(super) fn new(device: &wgpu::Device) -> Self {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("camera"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
        });
        let layout = bind_group_layout(device);
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("camera"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let maker = Maker {
            device,
            layout: pl,
            shader,
        };
        let targets = targets();
        let sky = maker.sky(&targets);
        let ground = maker.ground(&targets);
        let (boxes, shadows) = maker.boxes_and_shadows(&targets);
        Self {
            layout,
            sky,
            ground,
            boxes,
            shadows,
        }
    }
}

/// The bind-group layout: the uniforms (both stages), the ground texture
/// (fragment) and the shade heights (vertex), all as the shader declares.
fn bind_group_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("globals"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 1,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Uint,
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 2,
                visibility: wgpu::ShaderStages::VERTEX,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Uint,
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            },
        ],
    })
}

/// The colour and class targets, written as they are (no blending).
fn targets() -> [Option<wgpu::ColorTargetState>; 2] {
    [
        Some(wgpu::ColorTargetState {
            format: COLOR_FORMAT,
            blend: None,
            write_mask: wgpu::ColorWrites::ALL,
        }),
        Some(wgpu::ColorTargetState {
            format: SEG_FORMAT,
            blend: None,
            write_mask: wgpu::ColorWrites::ALL,
        }),
    ]
}

/// Shadows multiply the colour already there and leave the classes.
fn shadow_targets() -> [Option<wgpu::ColorTargetState>; 2] {
    [
        Some(wgpu::ColorTargetState {
            format: COLOR_FORMAT,
            blend: Some(wgpu::BlendState {
                color: wgpu::BlendComponent {
                    src_factor: wgpu::BlendFactor::Zero,
                    dst_factor: wgpu::BlendFactor::Src,
                    operation: wgpu::BlendOperation::Add,
                },
                alpha: wgpu::BlendComponent {
                    src_factor: wgpu::BlendFactor::Zero,
                    dst_factor: wgpu::BlendFactor::One,
                    operation: wgpu::BlendOperation::Add,
                },
            }),
            write_mask: wgpu::ColorWrites::ALL,
        }),
        Some(wgpu::ColorTargetState {
            format: SEG_FORMAT,
            blend: None,
            write_mask: wgpu::ColorWrites::empty(),
        }),
    ]
}

impl Maker<'_> {
    /// One pipeline of the camera's shader: entry points `vs` and `fs`
    /// (`vs` also labels it), vertex `buffers`, face culling, depth use and
    /// colour `targets`.
    fn pipeline(
        &self,
        vs: &str,
        fs: &str,
        buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
        cull: Option<wgpu::Face>,
        depth: DepthUse,
        targets: &[Option<wgpu::ColorTargetState>],
    ) -> wgpu::RenderPipeline {
        self.device
            .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(vs),
                layout: Some(&self.layout),
                vertex: wgpu::VertexState {
                    module: &self.shader,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers,
                },
                primitive: wgpu::PrimitiveState {
                    cull_mode: cull,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(depth.write),
                    depth_compare: Some(depth.compare),
                    stencil: depth.stencil,
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &self.shader,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets,
                }),
                multiview_mask: None,
                cache: None,
            })
    }

    /// The sky: one full-screen triangle, no vertex buffers, behind what
    /// is drawn (depth tested, not written).
    fn sky(&self, targets: &[Option<wgpu::ColorTargetState>]) -> wgpu::RenderPipeline {
        self.pipeline(
            "vs_sky",
            "fs_sky",
            &[],
            None,
            DepthUse::new(false, wgpu::CompareFunction::LessEqual),
            targets,
        )
    }

    /// The ground: a quad of positions (3 × f32).
    fn ground(&self, targets: &[Option<wgpu::ColorTargetState>]) -> wgpu::RenderPipeline {
        let ground_attrs = wgpu::vertex_attr_array![0 => Float32x3];
        self.pipeline(
            "vs_ground",
            "fs_ground",
            &[Some(wgpu::VertexBufferLayout {
                array_stride: 12,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &ground_attrs,
            })],
            None,
            DepthUse::new(true, wgpu::CompareFunction::Less),
            targets,
        )
    }

    /// The boxes and their shadows, which share the vertex layout: the
    /// cube's positions and normals, then one [`BoxInstance`] per box.
    /// Shadows pass the stencil once per pixel, so overlapping shadows do
    /// not darken twice.
    fn boxes_and_shadows(
        &self,
        targets: &[Option<wgpu::ColorTargetState>],
    ) -> (wgpu::RenderPipeline, wgpu::RenderPipeline) {
        let cube_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        let inst_attrs = wgpu::vertex_attr_array![2 => Float32x4, 3 => Float32x4, 4 => Float32x4];
        let box_buffers = [
            Some(wgpu::VertexBufferLayout {
                array_stride: 24,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &cube_attrs,
            }),
            Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<BoxInstance>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &inst_attrs,
            }),
        ];
        let boxes = self.pipeline(
            "vs_box",
            "fs_box",
            &box_buffers,
            Some(wgpu::Face::Back),
            DepthUse::new(true, wgpu::CompareFunction::Less),
            targets,
        );
        let once = wgpu::StencilFaceState {
            compare: wgpu::CompareFunction::Equal,
            fail_op: wgpu::StencilOperation::Keep,
            depth_fail_op: wgpu::StencilOperation::Keep,
            pass_op: wgpu::StencilOperation::IncrementClamp,
        };
        let shadows = self.pipeline(
            "vs_shadow",
            "fs_shadow",
            &box_buffers,
            None,
            DepthUse {
                write: false,
                compare: wgpu::CompareFunction::Less,
                stencil: wgpu::StencilState {
                    front: once,
                    back: once,
                    read_mask: 0xff,
                    write_mask: 0xff,
                },
            },
            &shadow_targets(),
        );
        (boxes, shadows)
    }
}
