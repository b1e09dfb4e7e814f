//! The camera, off-screen: wgpu renders the ego's 200×88 view into a colour
//! target and a segmentation target (u8 classes, no blending) in one pass,
//! and reads both back. Without a GPU it runs on Mesa's software Vulkan
//! driver (lavapipe); with one, on the GPU, with no change.

mod boxes;
mod ground;

use bytemuck::{Pod, Zeroable};
use glam::{DVec2, DVec3};
use wgpu::util::DeviceExt;

pub use boxes::{BoxInstance, class};
pub use ground::{GroundMap, TEXEL_M};

use crate::camera::CameraSpec;
use crate::town::Town;
use crate::weather::Weather;
use crate::world::World;

/// Why the renderer could not start or render.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No adapter at all (install Mesa's `mesa-vulkan-drivers` for a software one).
    #[error(
        "no graphics adapter found (on a machine without a GPU install Mesa's software Vulkan driver: apt-get install -y mesa-vulkan-drivers libvulkan1): {0}"
    )]
    NoAdapter(String),
    /// The device could not be created.
    #[error("cannot open the graphics device: {0}")]
    Device(String),
    /// Reading the images back failed.
    #[error("reading the camera images back failed: {0}")]
    Readback(String),
    /// The town is too large for one ground texture.
    #[error("the town's ground map needs {0} texels per side, more than the adapter's {1}")]
    TooLarge(u32, u32),
}

/// One camera frame: RGB and segmentation, 88 rows × 200 columns, row-major.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CameraImage {
    /// Width in pixels (200).
    pub width: u32,
    /// Height in pixels (88).
    pub height: u32,
    /// RGB, 3 bytes per pixel.
    pub rgb: Vec<u8>,
    /// Class per pixel (see [`class`]).
    pub seg: Vec<u8>,
}

impl CameraImage {
    /// Pixels of each class, classes 0..6.
    pub fn histogram(&self) -> [usize; 6] {
        let mut h = [0usize; 6];
        for &c in &self.seg {
            h[(c as usize).min(5)] += 1;
        }
        h
    }

    /// The segmentation in the colours CARLA's viewer uses.
    pub fn seg_colors(&self) -> Vec<u8> {
        const PALETTE: [[u8; 3]; 6] = [
            [70, 70, 70],
            [220, 20, 60],
            [244, 35, 232],
            [128, 64, 128],
            [0, 0, 142],
            [250, 170, 30],
        ];
        self.seg
            .iter()
            .flat_map(|&c| PALETTE[(c as usize).min(5)])
            .collect()
    }
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    inv_view_proj: [[f32; 4]; 4],
    eye: [f32; 4],
    sun_dir: [f32; 4],
    sun_color: [f32; 4],
    zenith: [f32; 4],
    horizon: [f32; 4],
    params: [f32; 4],
    ground: [f32; 4],
    misc: [f32; 4],
}

/// Per-town GPU resources: the ground map and the fixed boxes.
pub struct TownScene {
    bind_group: wgpu::BindGroup,
    ground_quad: wgpu::Buffer,
    statics: Vec<BoxInstance>,
    ground: (DVec2, DVec2, u32, u32),
}

/// Boxes farther than this from the camera are not drawn, m.
pub const DRAW_DISTANCE: f64 = 150.0;
/// Most boxes drawn in one frame.
const MAX_BOXES: usize = 8192;

/// The renderer.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter: String,
    layout: wgpu::BindGroupLayout,
    sky: wgpu::RenderPipeline,
    ground: wgpu::RenderPipeline,
    boxes: wgpu::RenderPipeline,
    uniforms: wgpu::Buffer,
    cube: wgpu::Buffer,
    instances: wgpu::Buffer,
    color: wgpu::Texture,
    seg: wgpu::Texture,
    depth: wgpu::TextureView,
    readback: (wgpu::Buffer, wgpu::Buffer),
    camera: CameraSpec,
    scratch: Vec<BoxInstance>,
}

const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const SEG_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R8Uint;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

fn padded(bytes_per_row: u32) -> u32 {
    bytes_per_row.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
}

impl Renderer {
    /// Opens the first adapter (GPU if there is one, else the software one).
    pub fn new() -> Result<Self, RenderError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: wgpu::Backends::VULKAN | wgpu::Backends::GL,
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            ..Default::default()
        }))
        .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("samdrive camera"),
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        let camera = CameraSpec::default();
        let (w, h) = camera.out;
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("camera"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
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
                        sample_type: wgpu::TextureSampleType::Float { filterable: false },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Uint,
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
            ],
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("camera"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let targets = [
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
        ];
        let pipeline = |vs: &str,
                        fs: &str,
                        buffers: &[Option<wgpu::VertexBufferLayout>],
                        depth_write: bool,
                        compare: wgpu::CompareFunction| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(vs),
                layout: Some(&pl),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers,
                },
                primitive: wgpu::PrimitiveState {
                    cull_mode: None,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(depth_write),
                    depth_compare: Some(compare),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &targets,
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let sky = pipeline(
            "vs_sky",
            "fs_sky",
            &[],
            false,
            wgpu::CompareFunction::LessEqual,
        );
        let ground_attrs = wgpu::vertex_attr_array![0 => Float32x3];
        let ground = pipeline(
            "vs_ground",
            "fs_ground",
            &[Some(wgpu::VertexBufferLayout {
                array_stride: 12,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &ground_attrs,
            })],
            true,
            wgpu::CompareFunction::Less,
        );
        let cube_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        let inst_attrs = wgpu::vertex_attr_array![2 => Float32x4, 3 => Float32x4, 4 => Float32x4];
        let boxes_pipeline = pipeline(
            "vs_box",
            "fs_box",
            &[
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
            ],
            true,
            wgpu::CompareFunction::Less,
        );
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let cube = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("cube"),
            contents: bytemuck::cast_slice(&boxes::cube()),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let instances = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("boxes"),
            size: (MAX_BOXES * std::mem::size_of::<BoxInstance>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let target = |format, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: None,
                size: wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let copy = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC;
        let color = target(COLOR_FORMAT, copy);
        let seg = target(SEG_FORMAT, copy);
        let depth = target(DEPTH_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT)
            .create_view(&Default::default());
        let readback_buffer = |bytes: u32| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("readback"),
                size: (padded(bytes * w) * h) as u64,
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            })
        };
        let readback = (readback_buffer(4), readback_buffer(1));
        Ok(Self {
            adapter: format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type),
            device,
            queue,
            layout,
            sky,
            ground,
            boxes: boxes_pipeline,
            uniforms,
            cube,
            instances,
            color,
            seg,
            depth,
            readback,
            camera,
            scratch: Vec::new(),
        })
    }

    /// The adapter in use, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu)`.
    pub fn adapter(&self) -> &str {
        &self.adapter
    }

    /// Uploads a town: its ground map and fixed boxes.
    pub fn prepare(&self, town: &Town) -> Result<TownScene, RenderError> {
        let map = GroundMap::new(town);
        let max = self.device.limits().max_texture_dimension_2d;
        if map.width > max || map.height > max {
            return Err(RenderError::TooLarge(map.width.max(map.height), max));
        }
        let size = wgpu::Extent3d {
            width: map.width,
            height: map.height,
            depth_or_array_layers: 1,
        };
        let texture = |format, data: &[u8]| {
            self.device.create_texture_with_data(
                &self.queue,
                &wgpu::TextureDescriptor {
                    label: Some("ground"),
                    size,
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage: wgpu::TextureUsages::TEXTURE_BINDING,
                    view_formats: &[],
                },
                wgpu::util::TextureDataOrder::LayerMajor,
                data,
            )
        };
        let albedo =
            texture(wgpu::TextureFormat::Rgba8Unorm, &map.albedo).create_view(&Default::default());
        let classes =
            texture(wgpu::TextureFormat::R8Uint, &map.classes).create_view(&Default::default());
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("town"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.uniforms.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&albedo),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::TextureView(&classes),
                },
            ],
        });
        // The ground quad reaches far past the town (its edge texels repeat).
        let (lo, hi) = (map.lo - 2000.0, map.hi + 2000.0);
        let quad: [[f32; 3]; 6] = [
            [lo.x as f32, lo.y as f32, 0.0],
            [hi.x as f32, lo.y as f32, 0.0],
            [hi.x as f32, hi.y as f32, 0.0],
            [lo.x as f32, lo.y as f32, 0.0],
            [hi.x as f32, hi.y as f32, 0.0],
            [lo.x as f32, hi.y as f32, 0.0],
        ];
        let ground_quad = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("ground quad"),
                contents: bytemuck::cast_slice(&quad),
                usage: wgpu::BufferUsages::VERTEX,
            });
        Ok(TownScene {
            bind_group,
            ground_quad,
            statics: boxes::static_boxes(town),
            ground: (map.lo, map.hi, map.width, map.height),
        })
    }

    /// Renders the ego's camera in `world` under `weather`.
    pub fn render(
        &mut self,
        scene: &TownScene,
        world: &World,
        weather: &Weather,
    ) -> Result<CameraImage, RenderError> {
        let m = world.measurements();
        let (pos, yaw) = m.ego.map_or((DVec2::ZERO, 0.0), |e| (e.pos, e.yaw));
        let pose = self.camera.pose(pos, yaw);
        let view_proj =
            (self.camera.projection_matrix(0.1, 1000.0) * self.camera.view_matrix(&pose)).as_mat4();
        let sun = weather.sun_direction();
        let c = |rgb: [u8; 3], w: f32| {
            [
                rgb[0] as f32 / 255.0,
                rgb[1] as f32 / 255.0,
                rgb[2] as f32 / 255.0,
                w,
            ]
        };
        let (glo, ghi, gw, gh) = scene.ground;
        let globals = Globals {
            view_proj: view_proj.to_cols_array_2d(),
            inv_view_proj: view_proj.inverse().to_cols_array_2d(),
            eye: [pose.eye.x as f32, pose.eye.y as f32, pose.eye.z as f32, 1.0],
            sun_dir: [
                sun[0] as f32,
                sun[1] as f32,
                sun[2] as f32,
                weather.sun_intensity as f32,
            ],
            sun_color: c(weather.sun_color, 1.0),
            zenith: c(weather.sky_zenith, 1.0),
            horizon: c(weather.sky_horizon, weather.visibility_m as f32),
            params: [
                weather.ambient as f32,
                weather.wetness as f32,
                weather.puddles as f32,
                weather.rain as f32,
            ],
            ground: [
                glo.x as f32,
                glo.y as f32,
                (1.0 / (ghi.x - glo.x)) as f32,
                (1.0 / (ghi.y - glo.y)) as f32,
            ],
            misc: [
                (m.frame % 1024) as f32,
                gw as f32,
                gh as f32,
                weather.cloudiness as f32,
            ],
        };
        self.queue
            .write_buffer(&self.uniforms, 0, bytemuck::bytes_of(&globals));

        // Boxes near the camera and not behind it.
        self.scratch.clear();
        let eye = DVec2::new(pose.eye.x, pose.eye.y);
        let fwd = DVec2::new(pose.forward.x, pose.forward.y).normalize_or_zero();
        let visible = |b: &BoxInstance| {
            let d = DVec2::new(b.centre[0] as f64, b.centre[1] as f64) - eye;
            let r = DVec3::new(b.half[0] as f64, b.half[1] as f64, b.half[2] as f64).length();
            d.length() < DRAW_DISTANCE + r && d.dot(fwd) > -r - 2.0
        };
        self.scratch
            .extend(scene.statics.iter().filter(|b| visible(b)).copied());
        let paints: Vec<_> = world.traffic().vehicles.iter().map(|v| v.paint).collect();
        let clothes: Vec<_> = world
            .walkers()
            .pedestrians
            .iter()
            .map(|p| p.clothes)
            .collect();
        let heights: Vec<_> = world
            .walkers()
            .pedestrians
            .iter()
            .map(|p| p.height)
            .collect();
        let mut dynamic = Vec::new();
        boxes::dynamic_boxes(world.town(), m, &paints, &clothes, &heights, &mut dynamic);
        self.scratch
            .extend(dynamic.into_iter().filter(|b| visible(b)));
        self.scratch.truncate(MAX_BOXES);
        self.queue
            .write_buffer(&self.instances, 0, bytemuck::cast_slice(&self.scratch));

        let (w, h) = self.camera.out;
        let color_view = self.color.create_view(&Default::default());
        let seg_view = self.seg.create_view(&Default::default());
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let clear = |v| wgpu::Operations {
                load: wgpu::LoadOp::Clear(v),
                store: wgpu::StoreOp::Store,
            };
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("camera"),
                color_attachments: &[
                    Some(wgpu::RenderPassColorAttachment {
                        view: &color_view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: clear(wgpu::Color::BLACK),
                    }),
                    Some(wgpu::RenderPassColorAttachment {
                        view: &seg_view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: clear(wgpu::Color::TRANSPARENT),
                    }),
                ],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &scene.bind_group, &[]);
            pass.set_pipeline(&self.ground);
            pass.set_vertex_buffer(0, scene.ground_quad.slice(..));
            pass.draw(0..6, 0..1);
            pass.set_pipeline(&self.boxes);
            pass.set_vertex_buffer(0, self.cube.slice(..));
            pass.set_vertex_buffer(1, self.instances.slice(..));
            pass.draw(0..36, 0..self.scratch.len() as u32);
            pass.set_pipeline(&self.sky);
            pass.draw(0..3, 0..1);
        }
        for (tex, buf, bytes) in [
            (&self.color, &self.readback.0, 4u32),
            (&self.seg, &self.readback.1, 1u32),
        ] {
            enc.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture: tex,
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer: buf,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(padded(bytes * w)),
                        rows_per_image: Some(h),
                    },
                },
                wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
            );
        }
        self.queue.submit([enc.finish()]);
        let (a, b) = (self.readback.0.slice(..), self.readback.1.slice(..));
        a.map_async(wgpu::MapMode::Read, |_| {});
        b.map_async(wgpu::MapMode::Read, |_| {});
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let mut rgb = Vec::with_capacity((w * h * 3) as usize);
        let mut seg = Vec::with_capacity((w * h) as usize);
        {
            let ca = a
                .get_mapped_range()
                .map_err(|e| RenderError::Readback(format!("{e:?}")))?;
            let cb = b
                .get_mapped_range()
                .map_err(|e| RenderError::Readback(format!("{e:?}")))?;
            for row in 0..h as usize {
                let r = &ca[row * padded(4 * w) as usize..][..(4 * w) as usize];
                rgb.extend(r.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]));
                seg.extend_from_slice(&cb[row * padded(w) as usize..][..w as usize]);
            }
        }
        self.readback.0.unmap();
        self.readback.1.unmap();
        Ok(CameraImage {
            width: w,
            height: h,
            rgb,
            seg,
        })
    }
}
