//! The wgpu renderer: an offscreen device (a GPU, or Mesa's lavapipe on the CPU), three
//! pipelines (the grid, meshes, particle impostors), 4x MSAA where the adapter allows,
//! and read-back into an [`Image`].

use std::sync::mpsc;

use bytemuck::{Pod, Zeroable};
use geometry::Aabb;
use glam::{DVec3, Vec3};
use wgpu::util::DeviceExt;

use crate::camera::{Camera, Projection, View};
use crate::image::Image;
use crate::scene::{Colour, Scene};
use crate::{RenderError, RenderResult};

const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Largest image side accepted.
pub const MAX_SIDE: u32 = 4096;

const COMMON_WGSL: &str = include_str!("shaders/common.wgsl");

/// An offscreen renderer. Creating one opens the device and compiles the pipelines (the
/// slow part on lavapipe); keep it and render many pictures with it.
#[derive(Debug)]
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    samples: u32,
    layout: wgpu::BindGroupLayout,
    particle_layout: wgpu::BindGroupLayout,
    mesh: wgpu::RenderPipeline,
    grid: wgpu::RenderPipeline,
    particles: wgpu::RenderPipeline,
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct MeshVertex {
    position: [f32; 3],
    normal: [f32; 3],
    colour: [f32; 4],
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct ParticleInstance {
    centre_radius: [f32; 4],
    colour: [f32; 4],
}

/// Mirrors `Frame` in common.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct FrameUniform {
    view_proj: [[f32; 4]; 4],
    view: [[f32; 4]; 4],
    proj: [[f32; 4]; 4],
    eye: [f32; 4],
    key_light: [f32; 4],
    fill_light: [f32; 4],
    background: [f32; 4],
    grid_origin: [f32; 4],
    grid_u: [f32; 4],
    grid_v: [f32; 4],
    grid_colour: [f32; 4],
}

fn vec4(v: DVec3, w: f32) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, w]
}

fn rgb4(c: Colour) -> [f32; 4] {
    let [r, g, b] = c.linear();
    [r, g, b, 1.0]
}

impl Renderer {
    /// Open the first Vulkan adapter (a GPU, or lavapipe) and build the pipelines.
    pub fn new() -> RenderResult<Renderer> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::VULKAN;
        // Validation only where the environment asks for it (WGPU_VALIDATION, WGPU_DEBUG).
        desc.flags = wgpu::InstanceFlags::empty().with_env();
        let instance = wgpu::Instance::new(desc);
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            ..Default::default()
        }))
        .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("render"),
            required_features: wgpu::Features::empty(),
            required_limits: wgpu::Limits::default(),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        let can_multisample = |f: wgpu::TextureFormat, resolve: bool| {
            let flags = adapter.get_texture_format_features(f).flags;
            flags.sample_count_supported(4)
                && (!resolve
                    || flags.contains(wgpu::TextureFormatFeatureFlags::MULTISAMPLE_RESOLVE))
        };
        let samples =
            if can_multisample(COLOUR_FORMAT, true) && can_multisample(DEPTH_FORMAT, false) {
                4
            } else {
                1
            };

        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("frame"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let particle_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("particles"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Storage { read_only: true },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let frame_only = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("frame"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let with_particles = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("frame and particles"),
            bind_group_layouts: &[Some(&layout), Some(&particle_layout)],
            immediate_size: 0,
        });
        let module = |name: &str, src: &str| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(name),
                source: wgpu::ShaderSource::Wgsl(format!("{COMMON_WGSL}\n{src}").into()),
            })
        };
        let pipeline = |name: &str,
                        pipeline_layout: &wgpu::PipelineLayout,
                        module: &wgpu::ShaderModule,
                        buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
                        topology: wgpu::PrimitiveTopology| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(name),
                layout: Some(pipeline_layout),
                vertex: wgpu::VertexState {
                    module,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers,
                },
                primitive: wgpu::PrimitiveState { topology, ..Default::default() },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: wgpu::MultisampleState { count: samples, ..Default::default() },
                fragment: Some(wgpu::FragmentState {
                    module,
                    entry_point: Some("fs_main"),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: COLOUR_FORMAT,
                        blend: None,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let mesh_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4];
        let mesh = pipeline(
            "mesh",
            &frame_only,
            &module("mesh", include_str!("shaders/mesh.wgsl")),
            &[Some(wgpu::VertexBufferLayout {
                array_stride: size_of::<MeshVertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &mesh_attrs,
            })],
            wgpu::PrimitiveTopology::TriangleList,
        );
        let grid = pipeline(
            "grid",
            &frame_only,
            &module("grid", include_str!("shaders/grid.wgsl")),
            &[],
            wgpu::PrimitiveTopology::TriangleList,
        );
        let particles = pipeline(
            "particles",
            &with_particles,
            &module("particles", include_str!("shaders/particles.wgsl")),
            &[],
            wgpu::PrimitiveTopology::TriangleList,
        );
        Ok(Renderer {
            device,
            queue,
            info,
            samples,
            layout,
            particle_layout,
            mesh,
            grid,
            particles,
        })
    }

    /// The adapter's name and driver, for benchmark reports ("llvmpipe (LLVM 15.0.6, 256 bits)").
    pub fn adapter(&self) -> String {
        let i = &self.info;
        if i.driver_info.is_empty() {
            i.name.clone()
        } else {
            format!("{} ({})", i.name, i.driver_info)
        }
    }

    /// Samples per pixel: 4 where the adapter can multisample, else 1.
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// `scene` from the named `view`, the camera fitted to the scene's bounds.
    pub fn render_view(
        &self,
        scene: &Scene,
        view: View,
        width: u32,
        height: u32,
    ) -> RenderResult<Image> {
        let camera = Camera::fit(view, &scene.aabb(), f64::from(width) / f64::from(height));
        self.render(scene, &camera, width, height)
    }

    /// `scene` through `camera` into a `width` x `height` image.
    pub fn render(
        &self,
        scene: &Scene,
        camera: &Camera,
        width: u32,
        height: u32,
    ) -> RenderResult<Image> {
        let side = MAX_SIDE.min(self.device.limits().max_texture_dimension_2d);
        if !(1..=side).contains(&width) || !(1..=side).contains(&height) {
            return Err(RenderError::Size { width, height, max: side });
        }
        let aspect = f64::from(width) / f64::from(height);
        let uniform = frame_uniform(scene, camera, aspect);
        let vertices = mesh_vertices(scene);
        let instances = particle_instances(scene, camera);
        let limits = self.device.limits();
        for (what, bytes, max) in [
            ("triangles", size_of_val(vertices.as_slice()), limits.max_buffer_size),
            (
                "particles",
                size_of_val(instances.as_slice()),
                limits.max_storage_buffer_binding_size,
            ),
        ] {
            if bytes as u64 > max {
                return Err(RenderError::TooLarge { what, bytes: bytes as u64, max });
            }
        }

        let device = &self.device;
        let frame_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("frame"),
            contents: bytemuck::bytes_of(&uniform),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("frame"),
            layout: &self.layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: frame_buffer.as_entire_binding(),
            }],
        });
        let vertex_buffer = (!vertices.is_empty()).then(|| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("meshes"),
                contents: bytemuck::cast_slice(&vertices),
                usage: wgpu::BufferUsages::VERTEX,
            })
        });
        let instance_buffer = (!instances.is_empty()).then(|| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("particles"),
                contents: bytemuck::cast_slice(&instances),
                usage: wgpu::BufferUsages::STORAGE,
            })
        });
        let particle_group = instance_buffer.as_ref().map(|b| {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("particles"),
                layout: &self.particle_layout,
                entries: &[wgpu::BindGroupEntry { binding: 0, resource: b.as_entire_binding() }],
            })
        });

        let size = wgpu::Extent3d { width, height, depth_or_array_layers: 1 };
        let texture = |label: &str, format, samples, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let attachment = wgpu::TextureUsages::RENDER_ATTACHMENT;
        let resolved =
            texture("resolved", COLOUR_FORMAT, 1, attachment | wgpu::TextureUsages::COPY_SRC);
        let resolved_view = resolved.create_view(&Default::default());
        let msaa = (self.samples > 1).then(|| {
            texture("msaa", COLOUR_FORMAT, self.samples, attachment)
                .create_view(&Default::default())
        });
        let depth = texture("depth", DEPTH_FORMAT, self.samples, attachment)
            .create_view(&Default::default());

        let bytes_per_row = (width * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: u64::from(bytes_per_row) * u64::from(height),
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });

        let mut encoder = device.create_command_encoder(&Default::default());
        {
            let [r, g, b] = Colour::BACKGROUND.linear();
            let (view, resolve_target) = match &msaa {
                Some(m) => (m, Some(&resolved_view)),
                None => (&resolved_view, None),
            };
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("scene"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: f64::from(r),
                            g: f64::from(g),
                            b: f64::from(b),
                            a: 1.0,
                        }),
                        // A multisampled target is resolved and then not needed; a
                        // single-sample one is what is copied out.
                        store: if msaa.is_some() {
                            wgpu::StoreOp::Discard
                        } else {
                            wgpu::StoreOp::Store
                        },
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &depth,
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
            pass.set_bind_group(0, &bind_group, &[]);
            if let Some(vb) = &vertex_buffer {
                pass.set_pipeline(&self.mesh);
                pass.set_vertex_buffer(0, vb.slice(..));
                pass.draw(0..vertices.len() as u32, 0..1);
            }
            if let Some(group) = &particle_group {
                pass.set_pipeline(&self.particles);
                pass.set_bind_group(1, group, &[]);
                pass.draw(0..6 * instances.len() as u32, 0..1);
            }
            // Last, so that the depth test skips it wherever something stands in front.
            if scene.grid {
                pass.set_pipeline(&self.grid);
                pass.draw(0..6, 0..1);
            }
        }
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &resolved,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(bytes_per_row),
                    rows_per_image: Some(height),
                },
            },
            size,
        );
        self.queue.submit([encoder.finish()]);

        let slice = readback.slice(..);
        let (tx, rx) = mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| RenderError::Readback(e.to_string()))?
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let mapped = slice.get_mapped_range().map_err(|e| RenderError::Readback(e.to_string()))?;
        let mut rgba = Vec::with_capacity(width as usize * height as usize * 4);
        for row in mapped.chunks(bytes_per_row as usize).take(height as usize) {
            rgba.extend_from_slice(&row[..width as usize * 4]);
        }
        drop(mapped);
        readback.unmap();
        Ok(Image { width, height, rgba })
    }
}

/// The camera, the lights (fixed to the camera, so every view is lit from the upper left)
/// and the grid plane for one picture.
fn frame_uniform(scene: &Scene, camera: &Camera, aspect: f64) -> FrameUniform {
    let to_f32 = |m: glam::DMat4| m.as_mat4().to_cols_array_2d();
    let view = camera.view_matrix();
    let proj = camera.projection_matrix(aspect);
    let back = camera.backward();
    let (right, up) = camera.right_up();
    let key = (-0.45 * right + 0.75 * up + 0.6 * back).normalize();
    let fill = (0.75 * right - 0.1 * up + 0.65 * back).normalize();
    let eye = if camera.is_orthographic() { vec4(back, 1.0) } else { vec4(camera.eye, 0.0) };
    let (origin, u, v, radius) = grid_plane(&scene.aabb(), camera, aspect);
    FrameUniform {
        view_proj: to_f32(proj * view),
        view: to_f32(view),
        proj: to_f32(proj),
        eye,
        key_light: vec4(key, 0.0),
        fill_light: vec4(fill, 0.0),
        background: rgb4(Colour::BACKGROUND),
        grid_origin: vec4(origin, radius as f32),
        grid_u: vec4(u, 0.0),
        grid_v: vec4(v, 0.0),
        grid_colour: rgb4(Colour::GRID_PLANE),
    }
}

/// Where the grid goes: a backdrop behind the scene when the camera looks horizontally
/// (front and side views, where the ground is seen edge-on), else the ground just under
/// the lowest point. Returns the plane's centre, its two axes and its radius.
fn grid_plane(bounds: &Aabb, camera: &Camera, aspect: f64) -> (DVec3, DVec3, DVec3, f64) {
    let bounds = if bounds.is_empty() { Aabb::new(DVec3::ZERO, DVec3::ZERO) } else { *bounds };
    let back = camera.backward();
    let centre = bounds.center();
    let size = (bounds.extents().length() / 2.0).max(0.01);
    let image_radius = match camera.projection {
        Projection::Orthographic { half_height } => half_height * (1.0 + aspect * aspect).sqrt(),
        Projection::Perspective { .. } => 0.0,
    };
    let radius = (2.5 * size).max(image_radius / 0.6);
    if back.z.abs() < 0.5 {
        let (right, up) = camera.right_up();
        // Snap the axes to the world's so that lines fall on round coordinates.
        let snap = |d: DVec3| {
            let a = d.abs();
            let axis = if a.x >= a.y && a.x >= a.z {
                DVec3::X
            } else if a.y >= a.z {
                DVec3::Y
            } else {
                DVec3::Z
            };
            axis * d.dot(axis).signum()
        };
        let depth = bounds.extents().dot(back.abs()) / 2.0;
        let origin = centre - back * (depth + 0.05 * size);
        return (origin, snap(right).abs(), snap(up).abs(), radius);
    }
    let z = bounds.min.z.min(0.0) - 1e-4 * size;
    (DVec3::new(centre.x, centre.y, z), DVec3::X, DVec3::Y, radius)
}

/// Cosine of the largest angle between faces that are shaded as one smooth surface; sharper
/// edges (a box's) stay crisp.
const CREASE_COS: f64 = 0.77; // 40 degrees

/// Every object's triangles in world space, three vertices each, with normals smoothed
/// across edges flatter than the crease angle.
fn mesh_vertices(scene: &Scene) -> Vec<MeshVertex> {
    let mut out = Vec::with_capacity(scene.face_count() * 3);
    for object in &scene.objects {
        let mesh = &object.mesh;
        let [r, g, b] = object.colour.linear();
        let colour = [r, g, b, 1.0];
        let world: Vec<DVec3> =
            mesh.vertices.iter().map(|v| object.pose.transform_point3(*v)).collect();
        // Area-weighted face normals, and each vertex's faces.
        let normals: Vec<DVec3> = mesh
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| world[i as usize]);
                (b - a).cross(c - a)
            })
            .collect();
        let mut start = vec![0u32; world.len() + 1];
        for t in &mesh.triangles {
            for &i in t {
                start[i as usize + 1] += 1;
            }
        }
        for i in 0..world.len() {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut faces = vec![0u32; start[world.len()] as usize];
        for (f, t) in mesh.triangles.iter().enumerate() {
            for &i in t {
                faces[fill[i as usize] as usize] = f as u32;
                fill[i as usize] += 1;
            }
        }
        for (f, t) in mesh.triangles.iter().enumerate() {
            let nf = normals[f].normalize_or_zero();
            for &i in t {
                let mut n = DVec3::ZERO;
                for &g in &faces[start[i as usize] as usize..start[i as usize + 1] as usize] {
                    let ng = normals[g as usize];
                    if ng.normalize_or_zero().dot(nf) >= CREASE_COS {
                        n += ng;
                    }
                }
                let n = n.normalize_or(nf);
                out.push(MeshVertex {
                    position: world[i as usize].as_vec3().to_array(),
                    normal: n.as_vec3().to_array(),
                    colour,
                });
            }
        }
    }
    out
}

/// Every particle that may be seen as an instance, nearest to the camera first, so that
/// the depth test rejects hidden ones before their fragments are shaded.
fn particle_instances(scene: &Scene, camera: &Camera) -> Vec<ParticleInstance> {
    let mut out = Vec::with_capacity(scene.particle_count());
    for cloud in &scene.particles {
        let [r, g, b] = cloud.colour.linear();
        let keep = outer_particles(&cloud.positions, cloud.radius);
        out.extend(cloud.positions.iter().zip(keep).filter(|(_, k)| *k).map(|(p, _)| {
            ParticleInstance {
                centre_radius: [p.x, p.y, p.z, cloud.radius],
                colour: [r, g, b, 1.0],
            }
        }));
    }
    let forward = (-camera.backward()).as_vec3();
    let depth = |p: &ParticleInstance| Vec3::from_slice(&p.centre_radius[..3]).dot(forward);
    // Stable, so equal depths keep their order and the picture stays deterministic.
    out.sort_by(|a, b| depth(a).total_cmp(&depth(b)));
    out
}

/// Which particles to draw: all but those deep inside the cloud, whose every neighbouring
/// cell (cells two radii wide, two cells around) holds a particle, so that at least two
/// cells of material lie in front of them from any side. Lavapipe shades every sample of
/// a 4x multisampled pixel, so the hidden inside of a dough block would cost most of its
/// picture. Sparse clouds, and clouds too spread out to bin cheaply, are drawn whole.
fn outer_particles(positions: &[Vec3], radius: f32) -> Vec<bool> {
    const REACH: i64 = 2;
    let all = vec![true; positions.len()];
    let h = 2.0 * radius;
    if positions.len() < 64
        || !h.is_finite()
        || h <= 0.0
        || positions.iter().any(|p| !p.is_finite())
    {
        return all;
    }
    let lo = positions.iter().fold(Vec3::INFINITY, |a, p| a.min(*p));
    let hi = positions.iter().fold(Vec3::NEG_INFINITY, |a, p| a.max(*p));
    let n = ((hi - lo) / h).floor().as_i64vec3() + 1;
    let cells = n.x as u128 * n.y as u128 * n.z as u128;
    if cells > 8 * positions.len() as u128 + 4096 {
        return all;
    }
    let (nx, ny, nz) = (n.x, n.y, n.z);
    let cell = |p: &Vec3| ((*p - lo) / h).floor().as_i64vec3().clamp(glam::I64Vec3::ZERO, n - 1);
    // Summed-volume table of occupied cells, one larger on each axis.
    let at = |x: i64, y: i64, z: i64| ((z * (ny + 1) + y) * (nx + 1) + x) as usize;
    let mut sum = vec![0u32; ((nx + 1) * (ny + 1) * (nz + 1)) as usize];
    for p in positions {
        let c = cell(p) + 1;
        sum[at(c.x, c.y, c.z)] = 1;
    }
    for z in 1..=nz {
        for y in 1..=ny {
            for x in 1..=nx {
                sum[at(x, y, z)] +=
                    sum[at(x - 1, y, z)] + sum[at(x, y - 1, z)] + sum[at(x, y, z - 1)]
                        - sum[at(x - 1, y - 1, z)]
                        - sum[at(x - 1, y, z - 1)]
                        - sum[at(x, y - 1, z - 1)]
                        + sum[at(x - 1, y - 1, z - 1)];
            }
        }
    }
    let window = (2 * REACH + 1).pow(3) as u32;
    positions
        .iter()
        .map(|p| {
            let c = cell(p);
            let (a, b) = (c - REACH, c + REACH + 1);
            if a.min_element() < 0 || b.x > nx || b.y > ny || b.z > nz {
                return true;
            }
            let occupied = sum[at(b.x, b.y, b.z)]
                + sum[at(a.x, a.y, b.z)]
                + sum[at(a.x, b.y, a.z)]
                + sum[at(b.x, a.y, a.z)]
                - sum[at(a.x, b.y, b.z)]
                - sum[at(b.x, a.y, b.z)]
                - sum[at(b.x, b.y, a.z)]
                - sum[at(a.x, a.y, a.z)];
            occupied < window
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lattice(n: usize, spacing: f32) -> Vec<Vec3> {
        let mut out = Vec::new();
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    out.push(Vec3::new(i as f32, j as f32, k as f32) * spacing);
                }
            }
        }
        out
    }

    #[test]
    fn only_the_inside_of_a_dense_block_is_skipped() {
        let s = 0.004;
        let block = lattice(20, s);
        let keep = outer_particles(&block, 0.6 * s);
        let kept = keep.iter().filter(|k| **k).count();
        assert!(kept < block.len() * 2 / 3, "{kept} of {} drawn", block.len());
        // The two outer layers are always drawn.
        for (p, k) in block.iter().zip(&keep) {
            let layer = (*p / s).round().min_element().min((19.0 - (*p / s).round()).min_element());
            if layer <= 1.0 {
                assert!(k, "{p} is in an outer layer");
            }
        }
        // A sparse cloud (radius much smaller than the spacing) is drawn whole.
        assert!(outer_particles(&block, 0.05 * s).iter().all(|k| *k));
    }
}
