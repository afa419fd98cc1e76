//! The stereo renderer on wgpu 30: both eyes side by side in one offscreen target (4× MSAA,
//! sRGB), read back as RGBA8 and written as PNG. On this machine it runs on lavapipe (Mesa's
//! CPU Vulkan driver); any Vulkan, Metal or DX12 adapter works the same.
//!
//! Drawing order: opaque objects and markers (depth write), the wireframe hulls and rays
//! (depth tested), then the translucent hulls far to near (depth tested, no depth write,
//! alpha blended).

use std::path::Path;

use wgpu::util::DeviceExt;

use super::{DrawList, EyeView, LineVertex, MeshVertex};

/// Rendering failed.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No adapter, device or buffer.
    #[error("render: {0}")]
    Gpu(String),
    /// The PNG could not be written or read.
    #[error("png {path}: {source}")]
    Png {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: PngError,
    },
}

/// Why a PNG could not be written or read (the cause of [`RenderError::Png`]).
#[derive(Debug, thiserror::Error)]
pub enum PngError {
    /// The file could not be opened or created.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// Encoding failed.
    #[error(transparent)]
    Encode(#[from] png::EncodingError),
    /// The file is not a readable PNG.
    #[error(transparent)]
    Decode(#[from] png::DecodingError),
    /// The PNG is not 8-bit RGBA, or too large.
    #[error("{0}")]
    Format(String),
}

fn gpu_err(e: impl std::fmt::Display) -> RenderError {
    RenderError::Gpu(e.to_string())
}

/// An RGBA8 image (sRGB), rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height * 4` bytes.
    pub rgba: Vec<u8>,
}

impl Image {
    /// Writes the image as PNG.
    pub fn write_png(&self, path: &Path) -> Result<(), RenderError> {
        let err = |source: PngError| RenderError::Png { path: path.display().to_string(), source };
        let file = std::fs::File::create(path).map_err(|e| err(e.into()))?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), self.width, self.height);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(|e| err(e.into()))?;
        w.write_image_data(&self.rgba).map_err(|e| err(e.into()))?;
        w.finish().map_err(|e| err(e.into()))
    }

    /// Reads an RGBA8 PNG.
    pub fn read_png(path: &Path) -> Result<Image, RenderError> {
        let err = |source: PngError| RenderError::Png { path: path.display().to_string(), source };
        let file = std::fs::File::open(path).map_err(|e| err(e.into()))?;
        let mut dec = png::Decoder::new(std::io::BufReader::new(file)).read_info().map_err(|e| err(e.into()))?;
        let size = dec.output_buffer_size().ok_or_else(|| err(PngError::Format("image too large".into())))?;
        let mut buf = vec![0; size];
        let info = dec.next_frame(&mut buf).map_err(|e| err(e.into()))?;
        if info.color_type != png::ColorType::Rgba || info.bit_depth != png::BitDepth::Eight {
            return Err(err(PngError::Format(format!("expected 8-bit RGBA, got {:?} {:?}", info.color_type, info.bit_depth))));
        }
        buf.truncate(info.buffer_size());
        Ok(Image { width: info.width, height: info.height, rgba: buf })
    }

    /// The fraction of pixels whose largest channel difference exceeds `threshold`, and the
    /// mean absolute channel difference (0..255). Images of different sizes differ fully.
    pub fn difference(&self, other: &Image, threshold: u8) -> (f64, f64) {
        if self.width != other.width || self.height != other.height {
            return (1.0, 255.0);
        }
        let mut over = 0usize;
        let mut sum = 0u64;
        for (a, b) in self.rgba.chunks_exact(4).zip(other.rgba.chunks_exact(4)) {
            let d = (0..4).map(|k| a[k].abs_diff(b[k])).max().unwrap_or(0);
            over += usize::from(d > threshold);
            sum += (0..4).map(|k| u64::from(a[k].abs_diff(b[k]))).sum::<u64>();
        }
        let n = (self.rgba.len() / 4).max(1);
        (over as f64 / n as f64, sum as f64 / (n * 4) as f64)
    }
}

/// The colour format of every target (swapchains included).
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
const SAMPLES: u32 = 4;

/// The renderer: device, pipelines and targets for one eye size.
#[derive(Debug)]
pub struct StereoRenderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    pipelines: ScenePipelines,
    msaa: wgpu::Texture,
    resolve: wgpu::Texture,
    depth: wgpu::Texture,
    readback: wgpu::Buffer,
    eye_width: u32,
    height: u32,
}

/// Bytes per row of the read-back buffer (a multiple of 256).
fn padded_row(width: u32) -> u32 {
    (width * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
}

impl StereoRenderer {
    /// A renderer for eyes of `eye_width × height` pixels (the target is twice as wide).
    pub fn try_new(eye_width: u32, height: u32) -> Result<StereoRenderer, RenderError> {
        pollster::block_on(Self::try_new_async(eye_width, height))
    }

    async fn try_new_async(eye_width: u32, height: u32) -> Result<StereoRenderer, RenderError> {
        if eye_width == 0 || height == 0 {
            return Err(RenderError::Gpu("the image size must be positive".into()));
        }
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: wgpu::Backends::all(),
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let adapter = tandem_hull::gpu::try_request_adapter(&instance).await.map_err(RenderError::Gpu)?;
        let info = adapter.get_info();
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("tandem-xr render"),
                required_features: wgpu::Features::empty(),
                required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
                ..Default::default()
            })
            .await
            .map_err(gpu_err)?;
        let pipelines = ScenePipelines::new(&device);
        let size = wgpu::Extent3d { width: eye_width * 2, height, depth_or_array_layers: 1 };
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
        let msaa = texture("msaa", COLOR_FORMAT, SAMPLES, wgpu::TextureUsages::RENDER_ATTACHMENT);
        let resolve = texture("resolve", COLOR_FORMAT, 1, wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC);
        let depth = texture("depth", DEPTH_FORMAT, SAMPLES, wgpu::TextureUsages::RENDER_ATTACHMENT);
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: u64::from(padded_row(eye_width * 2)) * u64::from(height),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Ok(StereoRenderer { device, queue, info, pipelines, msaa, resolve, depth, readback, eye_width, height })
    }

    /// The adapter's name and type (e.g. "llvmpipe (LLVM 15.0.6, 256 bits)", Cpu).
    pub fn adapter(&self) -> String {
        format!("{} ({:?}, {:?})", self.info.name, self.info.device_type, self.info.backend)
    }

    /// Whether the adapter is a CPU rasteriser (lavapipe).
    pub fn is_cpu(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// Renders both eyes (left half, right half) and waits until the GPU has finished.
    pub fn render(&self, list: &DrawList, eyes: &[EyeView; 2]) -> Result<(), RenderError> {
        let d = &self.device;
        let msaa_view = self.msaa.create_view(&Default::default());
        let resolve_view = self.resolve.create_view(&Default::default());
        let depth_view = self.depth.create_view(&Default::default());
        let mut encoder = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("stereo frame") });
        let (w, h) = (self.eye_width as f32, self.height as f32);
        let viewports = [[0.0, 0.0, w, h], [w, 0.0, w, h]];
        self.pipelines.encode(d, &mut encoder, list, eyes, viewports, &msaa_view, &depth_view, &resolve_view);
        encoder.copy_texture_to_buffer(
            self.resolve.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &self.readback,
                layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(padded_row(self.eye_width * 2)), rows_per_image: Some(self.height) },
            },
            wgpu::Extent3d { width: self.eye_width * 2, height: self.height, depth_or_array_layers: 1 },
        );
        self.queue.submit([encoder.finish()]);
        d.poll(wgpu::PollType::Wait { submission_index: None, timeout: None }).map_err(gpu_err)?;
        Ok(())
    }

    /// Renders and reads the frame back.
    pub fn render_image(&self, list: &DrawList, eyes: &[EyeView; 2]) -> Result<Image, RenderError> {
        self.render(list, eyes)?;
        let slice = self.readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device.poll(wgpu::PollType::Wait { submission_index: None, timeout: None }).map_err(gpu_err)?;
        rx.recv().map_err(|_| RenderError::Gpu("buffer mapping was dropped".into()))?.map_err(gpu_err)?;
        let width = self.eye_width * 2;
        let row = padded_row(width) as usize;
        let mut rgba = Vec::with_capacity((width * self.height * 4) as usize);
        {
            let view = slice.get_mapped_range().map_err(gpu_err)?;
            for y in 0..self.height as usize {
                rgba.extend_from_slice(&view[y * row..y * row + width as usize * 4]);
            }
        }
        self.readback.unmap();
        Ok(Image { width, height: self.height, rgba })
    }
}

/// The scene's pipelines on one device (colour [`COLOR_FORMAT`], depth, 4× MSAA): shared by the
/// offscreen renderer and the headset renderer, so both draw a draw list the same way.
#[derive(Debug)]
pub(crate) struct ScenePipelines {
    layout: wgpu::BindGroupLayout,
    opaque: wgpu::RenderPipeline,
    translucent: wgpu::RenderPipeline,
    lines: wgpu::RenderPipeline,
}

impl ScenePipelines {
    pub(crate) fn new(device: &wgpu::Device) -> ScenePipelines {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("shader.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("eye"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None },
                count: None,
            }],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("eye"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let mesh_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4];
        let line_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4];
        let pipeline = |label: &str, vs: &str, fs: &str, stride: usize, attrs: &[wgpu::VertexAttribute], topology, blend, depth_write: bool| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&pipeline_layout),
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers: &[Some(wgpu::VertexBufferLayout { array_stride: stride as u64, step_mode: wgpu::VertexStepMode::Vertex, attributes: attrs })],
                },
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState { format: COLOR_FORMAT, blend, write_mask: wgpu::ColorWrites::ALL })],
                }),
                primitive: wgpu::PrimitiveState { topology, cull_mode: None, ..Default::default() },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(depth_write),
                    depth_compare: Some(wgpu::CompareFunction::LessEqual),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: wgpu::MultisampleState { count: SAMPLES, ..Default::default() },
                multiview_mask: None,
                cache: None,
            })
        };
        let tri = wgpu::PrimitiveTopology::TriangleList;
        let mesh_stride = std::mem::size_of::<MeshVertex>();
        let opaque = pipeline("opaque", "vs_mesh", "fs_mesh", mesh_stride, &mesh_attrs, tri, None, true);
        let translucent = pipeline("translucent", "vs_mesh", "fs_mesh", mesh_stride, &mesh_attrs, tri, Some(wgpu::BlendState::ALPHA_BLENDING), false);
        let lines = pipeline("lines", "vs_line", "fs_line", std::mem::size_of::<LineVertex>(), &line_attrs, wgpu::PrimitiveTopology::LineList, None, true);
        ScenePipelines { layout, opaque, translucent, lines }
    }

    /// The 4× MSAA colour and depth targets of a size.
    pub(crate) fn targets(device: &wgpu::Device, width: u32, height: u32) -> (wgpu::Texture, wgpu::Texture) {
        let size = wgpu::Extent3d { width, height, depth_or_array_layers: 1 };
        let texture = |label: &str, format| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: SAMPLES,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                view_formats: &[],
            })
        };
        (texture("msaa", COLOR_FORMAT), texture("depth", DEPTH_FORMAT))
    }

    /// Encodes the stereo pass: each eye into its viewport (`[x, y, width, height]`, pixels) of
    /// the MSAA target, resolved into `resolve_view`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn encode(
        &self,
        device: &wgpu::Device,
        encoder: &mut wgpu::CommandEncoder,
        list: &DrawList,
        eyes: &[EyeView; 2],
        viewports: [[f32; 4]; 2],
        msaa_view: &wgpu::TextureView,
        depth_view: &wgpu::TextureView,
        resolve_view: &wgpu::TextureView,
    ) {
        let d = device;
        let buffer = |label: &str, bytes: &[u8], usage| d.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents: bytes, usage });
        let vb = wgpu::BufferUsages::VERTEX;
        // empty buffers are not allowed: pad with one unused vertex
        let (mesh_pad, line_pad) = ([MeshVertex::zeroed_one()], [LineVertex::zeroed_one()]);
        let opaque = buffer("opaque", bytemuck::cast_slice(if list.opaque.is_empty() { &mesh_pad[..] } else { &list.opaque[..] }), vb);
        let translucent = buffer("translucent", bytemuck::cast_slice(if list.translucent.is_empty() { &mesh_pad[..] } else { &list.translucent[..] }), vb);
        let lines = buffer("lines", bytemuck::cast_slice(if list.lines.is_empty() { &line_pad[..] } else { &list.lines[..] }), vb);
        let binds: Vec<wgpu::BindGroup> = eyes
            .iter()
            .map(|e| {
                let mut u = [0f32; 20];
                u[..16].copy_from_slice(&e.view_proj.to_cols_array());
                u[16..19].copy_from_slice(&e.eye_m.to_array());
                let ub = buffer("eye", bytemuck::cast_slice(&u), wgpu::BufferUsages::UNIFORM);
                d.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("eye"),
                    layout: &self.layout,
                    entries: &[wgpu::BindGroupEntry { binding: 0, resource: ub.as_entire_binding() }],
                })
            })
            .collect();
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("stereo"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: msaa_view,
                    resolve_target: Some(resolve_view),
                    depth_slice: None,
                    ops: wgpu::Operations { load: wgpu::LoadOp::Clear(wgpu::Color { r: 0.02, g: 0.025, b: 0.035, a: 1.0 }), store: wgpu::StoreOp::Discard },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: depth_view,
                    depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Discard }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            for (k, bind) in binds.iter().enumerate() {
                let [x, y, w, h] = viewports[k];
                pass.set_viewport(x, y, w, h, 0.0, 1.0);
                pass.set_bind_group(0, bind, &[]);
                if !list.opaque.is_empty() {
                    pass.set_pipeline(&self.opaque);
                    pass.set_vertex_buffer(0, opaque.slice(..));
                    pass.draw(0..list.opaque.len() as u32, 0..1);
                }
                if !list.lines.is_empty() {
                    pass.set_pipeline(&self.lines);
                    pass.set_vertex_buffer(0, lines.slice(..));
                    pass.draw(0..list.lines.len() as u32, 0..1);
                }
                if !list.translucent.is_empty() {
                    pass.set_pipeline(&self.translucent);
                    pass.set_vertex_buffer(0, translucent.slice(..));
                    pass.draw(0..list.translucent.len() as u32, 0..1);
                }
            }
        }
    }
}

trait ZeroedOne: bytemuck::Zeroable {
    fn zeroed_one() -> Self {
        Self::zeroed()
    }
}
impl ZeroedOne for MeshVertex {}
impl ZeroedOne for LineVertex {}
