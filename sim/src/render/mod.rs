//! The camera, off-screen: wgpu renders the ego's 200×88 view into a colour
//! target and a segmentation target (u8 classes, no blending) in one pass,
//! and reads both back. Without a GPU it runs on Mesa's software Vulkan
//! driver (lavapipe); with one, on the GPU, with no change.

pub mod adapter;
mod boxes;
mod cull;
mod curb;
mod ground;
mod pipelines;
mod scene;
mod shadow;
mod uniforms;

use glam::{DMat4, DVec2, DVec3};
use wgpu::util::DeviceExt;

pub use boxes::{BoxInstance, class};
pub use curb::{CURB_HEIGHT_M, curb_boxes, road_outlines};
pub use ground::{GroundMap, TEXEL_M};
pub use scene::{Looks, TownScene};
pub use shadow::{LIT, SHADE_CELL_M, SHADE_UNIT_M, ShadeHeights, shade_heights, sunlit};

use std::sync::{Arc, Mutex};

use pipelines::Pipelines;
use scene::SunGround;
use uniforms::Globals;

use crate::camera::CameraSpec;
use crate::town::Town;
use crate::weather::Weather;
use crate::world::{Measurements, World};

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
    /// Uploading a town's ground texture failed.
    #[error("uploading the ground texture failed: {0}")]
    Bake(String),
    /// Only Mesa's software OpenGL is there, and it was not asked for.
    #[error(
        "only Mesa's software OpenGL can render here: half the camera speed of its software Vulkan driver, and two of it in one process have crashed; install the Vulkan driver (apt-get install -y mesa-vulkan-drivers libvulkan1, or run scripts/setup as root), or set SAMDRIVE_GL=1 to use OpenGL anyway (then one renderer per process: --workers 1)"
    )]
    SoftwareGlOnly,
    /// A second software-GL renderer in one process.
    #[error(
        "a second software-OpenGL renderer in this process (two crashed inside Mesa's swrast_dri.so): run with --workers 1, or install Mesa's Vulkan driver (apt-get install -y mesa-vulkan-drivers libvulkan1)"
    )]
    SecondSoftwareGl,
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

/// Where a renderer's time went, summed over the frames it rendered: wall
/// time of the calling thread, measured for reports (`sim bench-render`),
/// never read by the simulation.
#[derive(Clone, Copy, Debug, Default)]
pub struct RenderStats {
    /// Frames rendered.
    pub frames: u64,
    /// Boxes drawn (after culling).
    pub boxes: u64,
    /// Shadow casters drawn.
    pub casters: u64,
    /// Culling, instance and uniform upload, command encoding, s.
    pub prepare_s: f64,
    /// Submission until the images are in mappable memory (the driver's
    /// vertex work and rasterisation on a software adapter), s.
    pub execute_s: f64,
    /// Copying the mapped images into the frame, s.
    pub readback_s: f64,
}

impl RenderStats {
    /// What was added since `earlier` (a snapshot of the same renderer).
    pub fn since(&self, earlier: &RenderStats) -> RenderStats {
        RenderStats {
            frames: self.frames - earlier.frames,
            boxes: self.boxes - earlier.boxes,
            casters: self.casters - earlier.casters,
            prepare_s: self.prepare_s - earlier.prepare_s,
            execute_s: self.execute_s - earlier.execute_s,
            readback_s: self.readback_s - earlier.readback_s,
        }
    }
}

/// What a baked ground depends on of a weather: its sun's direction.
fn sun_key(weather: &Weather) -> (u64, u64) {
    (
        weather.sun_altitude_deg.to_bits(),
        weather.sun_azimuth_deg.to_bits(),
    )
}

/// Boxes farther than this from the camera are not drawn, m.
pub const DRAW_DISTANCE: f64 = 150.0;
/// What moves casts a shadow only this close to the camera, m.
pub const SHADOW_DISTANCE: f64 = 40.0;
/// Most boxes drawn in one frame (shadow casters included).
const MAX_BOXES: usize = 8192;

/// The renderer.
pub struct Renderer {
    /// Held while this renderer uses software GL (one per process).
    _gl_claim: Option<adapter::SoftwareGlClaim>,
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter: String,
    pipelines: Pipelines,
    uniforms: wgpu::Buffer,
    cube: wgpu::Buffer,
    cube_indices: wgpu::Buffer,
    instances: wgpu::Buffer,
    color: wgpu::Texture,
    seg: wgpu::Texture,
    color_view: wgpu::TextureView,
    seg_view: wgpu::TextureView,
    depth: wgpu::TextureView,
    readback: (wgpu::Buffer, wgpu::Buffer),
    camera: CameraSpec,
    scratch: Vec<BoxInstance>,
    dynamic: Vec<BoxInstance>,
    stats: RenderStats,
}

const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const SEG_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R8Uint;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth24PlusStencil8;
const CUBE_INDICES: u32 = 36;

fn padded(bytes_per_row: u32) -> u32 {
    bytes_per_row.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
}

/// A `w`×`h` render target of `format`: one of the camera's images, made
/// once by [`Renderer::new`] (a function so that stays short).
fn target(
    device: &wgpu::Device,
    (w, h): (u32, u32),
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
) -> wgpu::Texture {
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
}

/// A mappable buffer for a `w`×`h` image of `bytes` per pixel, its rows
/// padded to wgpu's copy alignment ([`padded`]).
fn readback_buffer(device: &wgpu::Device, (w, h): (u32, u32), bytes: u32) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: (padded(bytes * w) * h) as u64,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    })
}

impl Renderer {
    /// Opens the best adapter [`adapter::choose`] allows: Vulkan (a GPU's,
    /// else Mesa's lavapipe), GL on a GPU, software GL only with
    /// `SAMDRIVE_GL=1`.
    pub fn new() -> Result<Self, RenderError> {
        let backends = wgpu::Backends::VULKAN | wgpu::Backends::GL;
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends,
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let mut adapters = pollster::block_on(instance.enumerate_adapters(backends));
        let candidates: Vec<adapter::Candidate> = adapters
            .iter()
            .map(|a| adapter::Candidate::of(&a.get_info()))
            .collect();
        let pick = adapter::choose(&candidates, adapter::gl_allowed())?;
        let gl_claim = adapter::is_software_gl(candidates[pick])
            .then(adapter::claim_software_gl)
            .transpose()?;
        let adapter = adapters.swap_remove(pick);
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("samdrive camera"),
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        let camera = CameraSpec::default();
        let (w, h) = camera.out;
        let pipelines = Pipelines::new(&device);
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let (cube_vertices, cube_index_list) = boxes::cube();
        let cube = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("cube"),
            contents: bytemuck::cast_slice(&cube_vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let cube_indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("cube indices"),
            contents: bytemuck::cast_slice(&cube_index_list),
            usage: wgpu::BufferUsages::INDEX,
        });
        let instances = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("boxes"),
            size: (MAX_BOXES * std::mem::size_of::<BoxInstance>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let copy = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC;
        let color = target(&device, (w, h), COLOR_FORMAT, copy);
        let seg = target(&device, (w, h), SEG_FORMAT, copy);
        let depth = target(
            &device,
            (w, h),
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        )
        .create_view(&Default::default());
        let readback = (
            readback_buffer(&device, (w, h), 4),
            readback_buffer(&device, (w, h), 1),
        );
        Ok(Self {
            _gl_claim: gl_claim,
            adapter: format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type),
            color_view: color.create_view(&Default::default()),
            seg_view: seg.create_view(&Default::default()),
            device,
            queue,
            pipelines,
            uniforms,
            cube,
            cube_indices,
            instances,
            color,
            seg,
            depth,
            readback,
            camera,
            scratch: Vec::new(),
            dynamic: Vec::new(),
            stats: RenderStats::default(),
        })
    }

    /// The adapter in use, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu)`.
    pub fn adapter(&self) -> &str {
        &self.adapter
    }

    /// Where the time went since the renderer was made.
    pub fn stats(&self) -> RenderStats {
        self.stats
    }

    /// Uploads a town: its ground map and fixed boxes (with its curbs,
    /// traced from the ground map).
    pub fn prepare(&self, town: &Town) -> Result<TownScene, RenderError> {
        let map = GroundMap::new(town);
        let max = self.device.limits().max_texture_dimension_2d;
        if map.width > max || map.height > max {
            return Err(RenderError::TooLarge(map.width.max(map.height), max));
        }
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
        let mut statics = boxes::static_boxes(town);
        let casters = statics.len();
        statics.extend(curb::curb_boxes(&map, town.scenery().style.curb));
        Ok(TownScene {
            ground_quad,
            statics,
            casters,
            map,
            suns: Mutex::new(Vec::new()),
        })
    }

    /// Bakes `scene`'s ground under `weather`'s sun now rather than at the
    /// first frame that needs it. A long run that bakes every sun it will
    /// meet before its first episode takes that memory up front (tens of MB
    /// per town and sun, and as much again while baking): its later frames
    /// allocate nothing new, and a run that does not fit fails at its start,
    /// not hours in. The images do not change: a baked ground depends on the
    /// town and the sun only.
    pub fn bake(&self, scene: &TownScene, weather: &Weather) -> Result<(), RenderError> {
        // Most weathers of a plan share a sun already baked: nothing to
        // upload, nothing to wait for.
        if scene.has_sun(sun_key(weather)) {
            return Ok(());
        }
        self.sun_ground(scene, weather);
        // The ground's upload waits in a staging buffer for the next
        // submission; submitted and finished here, so that suns baked one
        // after another hold one upload at a time, not all of them.
        self.queue.submit([]);
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Bake(e.to_string()))?;
        Ok(())
    }

    /// The ground under `weather`'s sun, baked on first use.
    fn sun_ground(&self, scene: &TownScene, weather: &Weather) -> Arc<SunGround> {
        let key = sun_key(weather);
        let mut suns = scene.suns.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(s) = suns.iter().find(|s| s.key == key) {
            return s.clone();
        }
        let (map, casters) = (&scene.map, &scene.statics[..scene.casters]);
        let sun = DVec3::from(weather.sun_direction());
        let lit = shadow::sunlit(map, casters, sun);
        let shade = shadow::shade_heights(map, casters, sun);
        let texture = |label, (width, height): (usize, usize), format, data: &[u8]| {
            self.device
                .create_texture_with_data(
                    &self.queue,
                    &wgpu::TextureDescriptor {
                        label: Some(label),
                        size: wgpu::Extent3d {
                            width: width as u32,
                            height: height as u32,
                            depth_or_array_layers: 1,
                        },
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
                .create_view(&Default::default())
        };
        let view = texture(
            "ground",
            (map.width as usize, map.height as usize),
            wgpu::TextureFormat::Rgba8Uint,
            &map.texels(&lit),
        );
        let shade_view = texture(
            "shade heights",
            (shade.width, shade.height),
            wgpu::TextureFormat::R8Uint,
            &shade.units,
        );
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("town"),
            layout: &self.pipelines.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.uniforms.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::TextureView(&shade_view),
                },
            ],
        });
        let s = Arc::new(SunGround {
            key,
            sunlit: lit,
            shade: (shade.west, shade.north, shade.width, shade.height),
            bind_group,
        });
        suns.push(s.clone());
        s
    }

    /// Renders the ego's camera in `world` under `weather`.
    pub fn render(
        &mut self,
        scene: &TownScene,
        world: &World,
        weather: &Weather,
    ) -> Result<CameraImage, RenderError> {
        self.render_frame(
            scene,
            world.town(),
            world.measurements(),
            &Looks::of(world),
            weather,
        )
    }

    /// Renders the ego's camera for measurements taken from a world of
    /// `town` whose agents look like `looks` (a recorded frame renders the
    /// same as the live one).
    pub fn render_frame(
        &mut self,
        scene: &TownScene,
        town: &Town,
        m: &Measurements,
        looks: &Looks,
        weather: &Weather,
    ) -> Result<CameraImage, RenderError> {
        let t0 = std::time::Instant::now();
        let sun_ground = self.sun_ground(scene, weather);
        let (pos, yaw) = m.ego.map_or((DVec2::ZERO, 0.0), |e| (e.pos, e.yaw));
        let pose = self.camera.pose(pos, yaw);
        let view_proj_d =
            self.camera.projection_matrix(0.1, 1000.0) * self.camera.view_matrix(&pose);
        let sun = weather.sun_direction();
        let globals = uniforms::globals(
            view_proj_d,
            pose.eye,
            weather,
            &scene.map,
            m.frame,
            sun_ground.shade,
        );
        self.queue
            .write_buffer(&self.uniforms, 0, bytemuck::bytes_of(&globals));

        let eye = pose.eye;
        let drawn = self.visible_boxes(scene, town, m, looks, view_proj_d, eye);
        // Shadows of what moves, where the sun is up and bright enough to
        // cast them.
        if sun[2] > 0.05 && globals.ground_sun.iter().any(|&v| v > 0.02) {
            self.add_shadow_casters(scene, &sun_ground, m, looks, eye, sun);
        }
        let casters = self.scratch.len() - drawn;
        self.queue
            .write_buffer(&self.instances, 0, bytemuck::cast_slice(&self.scratch));

        let (w, h) = self.camera.out;
        let mut enc = self.device.create_command_encoder(&Default::default());
        self.encode_pass(&mut enc, scene, &sun_ground, drawn, casters);
        self.encode_copies(&mut enc, w, h);
        let t1 = std::time::Instant::now();
        self.execute(enc)?;
        let t2 = std::time::Instant::now();
        let (rgb, seg) = self.read_back(w, h)?;
        let t3 = std::time::Instant::now();
        self.stats.frames += 1;
        self.stats.boxes += drawn as u64;
        self.stats.casters += casters as u64;
        self.stats.prepare_s += (t1 - t0).as_secs_f64();
        self.stats.execute_s += (t2 - t1).as_secs_f64();
        self.stats.readback_s += (t3 - t2).as_secs_f64();
        Ok(CameraImage {
            width: w,
            height: h,
            rgb,
            seg,
        })
    }

    /// Fills `self.scratch` with the boxes in the frustum of `view_proj_d`
    /// and within [`DRAW_DISTANCE`] of `eye` (the town's fixed ones, then
    /// what moves), nearest first so the depth test spares the pixels they
    /// hide, at most [`MAX_BOXES`]; returns how many (the boxes drawn).
    /// Apart from [`Renderer::render_frame`] so culling reads on its own.
    fn visible_boxes(
        &mut self,
        scene: &TownScene,
        town: &Town,
        m: &Measurements,
        looks: &Looks,
        view_proj_d: DMat4,
        eye: DVec3,
    ) -> usize {
        let frustum = cull::Frustum::new(view_proj_d, eye, DRAW_DISTANCE);
        let visible = |b: &BoxInstance| frustum.sees_box(b);
        self.scratch.clear();
        self.scratch
            .extend(scene.statics.iter().filter(|b| visible(b)).copied());
        self.dynamic.clear();
        let near = |p: DVec2, r: f64| frustum.sees(DVec3::new(p.x, p.y, 1.0), r);
        boxes::dynamic_boxes(town, m, looks, near, &mut self.dynamic);
        self.scratch
            .extend(self.dynamic.iter().filter(|b| visible(b)).copied());
        let key = |b: &BoxInstance| cull::bounding_sphere(b).0.distance_squared(eye);
        self.scratch.sort_by(|a, b| key(a).total_cmp(&key(b)));
        self.scratch.truncate(MAX_BOXES);
        self.scratch.len()
    }

    /// Appends to `self.scratch`, while it has room, the shadow casters of
    /// what moves: those within [`SHADOW_DISTANCE`] of `eye` whose shadow
    /// can fall where the ground sees the sun (`sun`, a unit vector towards
    /// it, as [`Weather::sun_direction`]). Apart from
    /// [`Renderer::render_frame`] so the shadow rule reads on its own.
    fn add_shadow_casters(
        &mut self,
        scene: &TownScene,
        sun_ground: &SunGround,
        m: &Measurements,
        looks: &Looks,
        eye: DVec3,
        sun: [f64; 3],
    ) {
        let map = &scene.map;
        let sun_at = |p: DVec2| {
            map.texel_at(p)
                .map_or(1.0, |i| sun_ground.sunlit[i] as f32 / LIT as f32)
        };
        let drawn = self.scratch.len();
        self.dynamic.clear();
        boxes::shadow_casters(m, &looks.heights, &mut self.dynamic);
        let sun = DVec3::from(sun);
        let casts = |b: &BoxInstance| {
            b.centre().truncate().distance(eye.truncate()) < SHADOW_DISTANCE
                && shadow::reaches_sun(b, sun, sun_at)
        };
        let room = MAX_BOXES - drawn;
        self.scratch
            .extend(self.dynamic.iter().filter(|b| casts(b)).take(room).copied());
    }

    /// Records the camera's one render pass into `enc`: the first `drawn`
    /// instances as boxes, then the ground, then the `casters` instances
    /// after them as shadows, then the sky. Apart from
    /// [`Renderer::render_frame`] because the pass set-up is long and
    /// independent of what was culled.
    fn encode_pass(
        &self,
        enc: &mut wgpu::CommandEncoder,
        scene: &TownScene,
        sun_ground: &SunGround,
        drawn: usize,
        casters: usize,
    ) {
        let clear = |v| wgpu::Operations {
            load: wgpu::LoadOp::Clear(v),
            store: wgpu::StoreOp::Store,
        };
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("camera"),
            color_attachments: &[
                Some(wgpu::RenderPassColorAttachment {
                    view: &self.color_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: clear(wgpu::Color::BLACK),
                }),
                Some(wgpu::RenderPassColorAttachment {
                    view: &self.seg_view,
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
                stencil_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(0),
                    store: wgpu::StoreOp::Discard,
                }),
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, &sun_ground.bind_group, &[]);
        // Boxes first (nearest first), then the ground where they left
        // it visible, then shadows on it, then the sky behind all.
        let box_bytes = std::mem::size_of::<BoxInstance>() as u64;
        pass.set_pipeline(&self.pipelines.boxes);
        pass.set_vertex_buffer(0, self.cube.slice(..));
        pass.set_index_buffer(self.cube_indices.slice(..), wgpu::IndexFormat::Uint16);
        if drawn > 0 {
            pass.set_vertex_buffer(1, self.instances.slice(..drawn as u64 * box_bytes));
            pass.draw_indexed(0..CUBE_INDICES, 0, 0..drawn as u32);
        }
        pass.set_pipeline(&self.pipelines.ground);
        pass.set_vertex_buffer(0, scene.ground_quad.slice(..));
        pass.draw(0..6, 0..1);
        if casters > 0 {
            pass.set_pipeline(&self.pipelines.shadows);
            pass.set_stencil_reference(0);
            pass.set_vertex_buffer(0, self.cube.slice(..));
            pass.set_vertex_buffer(
                1,
                self.instances
                    .slice(drawn as u64 * box_bytes..self.scratch.len() as u64 * box_bytes),
            );
            pass.draw_indexed(0..CUBE_INDICES, 0, 0..casters as u32);
        }
        pass.set_pipeline(&self.pipelines.sky);
        pass.draw(0..3, 0..1);
    }

    /// Records into `enc` the copies of the `w`×`h` colour and class
    /// targets into the readback buffers (rows padded to wgpu's alignment).
    fn encode_copies(&self, enc: &mut wgpu::CommandEncoder, w: u32, h: u32) {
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
    }

    /// Submits `enc` and waits until both readback buffers are mapped: the
    /// span [`RenderStats::execute_s`] measures, hence apart from
    /// [`Renderer::read_back`].
    fn execute(&self, enc: wgpu::CommandEncoder) -> Result<(), RenderError> {
        self.queue.submit([enc.finish()]);
        let (a, b) = (self.readback.0.slice(..), self.readback.1.slice(..));
        a.map_async(wgpu::MapMode::Read, |_| {});
        b.map_async(wgpu::MapMode::Read, |_| {});
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        Ok(())
    }

    /// Copies the mapped `w`×`h` images out of the readback buffers (RGBA
    /// to RGB, padding dropped) and unmaps them: the span
    /// [`RenderStats::readback_s`] measures. Returns (RGB, classes).
    fn read_back(&self, w: u32, h: u32) -> Result<(Vec<u8>, Vec<u8>), RenderError> {
        let (a, b) = (self.readback.0.slice(..), self.readback.1.slice(..));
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
        Ok((rgb, seg))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shader_reads_shade_heights_in_shadow_rs_units() {
        let src = include_str!("shader.wgsl");
        for (name, v) in [("SHADE_CELL", SHADE_CELL_M), ("SHADE_UNIT", SHADE_UNIT_M)] {
            let line = format!("const {name}: f32 = {:?};", v as f32);
            assert!(src.contains(&line), "shader.wgsl lacks `{line}`");
        }
    }
}
