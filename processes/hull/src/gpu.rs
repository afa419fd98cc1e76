//! The GPU path (wgpu compute shaders, WGSL): the spatial-hash reduction of padded hulls, and
//! the device that the `apex` module's apex search runs on.
//!
//! Points are hashed into cells on the CPU (the cell table is a sequential, deterministic
//! structure); the reduction of every cell to its extreme points along ±x, ±y, ±z, the O(n)
//! part, runs on the GPU with exact 64-bit keys built from the f64 bits (`reduce.wgsl`), so it
//! keeps exactly the points the CPU keeps. The offset measurement and the Minkowski padding
//! run as on the CPU, and the exact hulls with the GPU's apex search (the `apex` module), so
//! [`try_padded_hull_gpu`] has the same guarantee as [`crate::try_padded_hull`] and, for the
//! same input, the same hull vertices and volume (coplanar facets may be triangulated
//! otherwise).
//!
//! Adapter discovery asks for a high-performance adapter on every backend, then for a fallback
//! (software) adapter; on machines without a GPU, Mesa's lavapipe (a CPU Vulkan driver) serves.

use crate::error::HullError;
use crate::padded::{
    finish_clustering, padded_hull_with, try_assign_cells, Clustering, PaddedHull, PaddingParams,
};
use glam::DVec3;
use wgpu::util::DeviceExt;

const WORKGROUP: u32 = 256;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    n: u32,
    row: u32,
    pad: [u32; 2],
}

/// A GPU device with the reduction and apex-search pipelines.
pub struct GpuContext {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    layout: wgpu::BindGroupLayout,
    passes: [wgpu::ComputePipeline; 3],
    pub(crate) apex_layout: wgpu::BindGroupLayout,
    /// `classify`, then `apex` (apex.wgsl).
    pub(crate) apex_passes: [wgpu::ComputePipeline; 2],
    info: wgpu::AdapterInfo,
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuContext")
            .field("adapter", &self.adapter_name())
            .finish()
    }
}

fn gpu_err(e: impl std::fmt::Display) -> HullError {
    HullError::Gpu(e.to_string())
}

/// A wgpu adapter of `instance`: a high-performance one, else the fallback (software) adapter;
/// the error says what was tried and what to install. The one adapter choice of the hull
/// library's GPU path and of xr's offscreen renderer.
pub async fn try_request_adapter(instance: &wgpu::Instance) -> Result<wgpu::Adapter, String> {
    let mut tried = Vec::new();
    for fallback in [false, true] {
        match instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: fallback,
                compatible_surface: None,
                ..Default::default()
            })
            .await
        {
            Ok(a) => return Ok(a),
            Err(e) => tried.push(format!("fallback={fallback}: {e}")),
        }
    }
    Err(format!("no GPU adapter (install mesa-vulkan-drivers for lavapipe: bash tools/setup.sh): {}", tried.join("; ")))
}

impl GpuContext {
    /// Finds an adapter (high-performance first, then a fallback adapter) and builds the
    /// pipelines. Fails with [`HullError::Gpu`] when no adapter or device is available.
    pub fn try_new() -> Result<Self, HullError> {
        pollster::block_on(Self::try_new_async())
    }

    async fn try_new_async() -> Result<Self, HullError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: wgpu::Backends::all(),
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let adapter = try_request_adapter(&instance).await.map_err(HullError::Gpu)?;
        let info = adapter.get_info();
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("tandem-hull"),
                required_features: wgpu::Features::empty(),
                required_limits: adapter.limits(),
                ..Default::default()
            })
            .await
            .map_err(gpu_err)?;
        // reduce.wgsl: coords, cell (read); best_hi, best_lo, best_idx (read-write); params
        let (layout, passes) = compute_pipelines(
            &device,
            "reduce.wgsl",
            include_str!("reduce.wgsl"),
            &[true, true, false, false, false],
            ["pass_hi", "pass_lo", "pass_idx"],
        );
        // apex.wgsl: points, planes, thresholds (read); assign, dist, face_best, face_idx
        // (read-write); params
        let (apex_layout, apex_passes) = compute_pipelines(
            &device,
            "apex.wgsl",
            include_str!("apex.wgsl"),
            &[true, true, true, false, false, false, false],
            ["classify", "apex"],
        );
        Ok(Self {
            device,
            queue,
            layout,
            passes,
            apex_layout,
            apex_passes,
            info,
        })
    }

    /// The adapter's name and backend, e.g. "llvmpipe (LLVM 19.1.7, 256 bits) (Vulkan)".
    pub fn adapter_name(&self) -> String {
        format!("{} ({:?})", self.info.name, self.info.backend)
    }

    /// Whether the adapter is a CPU emulation (lavapipe, WARP, SwiftShader).
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// Spatial-hash clustering as [`crate::try_cluster`], with the per-cell reduction on the
    /// GPU; the result equals the CPU's bit for bit.
    pub fn try_cluster(&self, points: &[DVec3], cell_m: f64) -> Result<Clustering, HullError> {
        let cells = try_assign_cells(points, cell_m)?;
        if points.is_empty() {
            return Ok(finish_clustering(points, &cells.cell_of, &[]));
        }
        let n = u32::try_from(points.len()).map_err(|_| HullError::TooManyPoints(points.len()))?;
        let mut words: Vec<u32> = Vec::with_capacity(points.len() * 6);
        for p in points {
            for c in p.to_array() {
                // -0.0 == 0.0 in f64: give both the same key.
                let bits = if c == 0.0 { 0u64 } else { c.to_bits() };
                words.push(bits as u32);
                words.push((bits >> 32) as u32);
            }
        }
        let slots = cells.count * 6;
        let init = vec![u32::MAX; slots];
        let d = &self.device;
        let buffer = |label: &str, data: &[u32], usage: wgpu::BufferUsages| {
            d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytemuck::cast_slice(data),
                usage,
            })
        };
        let rw = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
        let coords = buffer("coords", &words, wgpu::BufferUsages::STORAGE);
        let cell = buffer("cell", &cells.cell_of, wgpu::BufferUsages::STORAGE);
        let best_hi = buffer("best_hi", &init, rw);
        let best_lo = buffer("best_lo", &init, rw);
        let best_idx = buffer("best_idx", &init, rw);
        let (gx, gy, row) = self.dispatch_size(n);
        let params = Params {
            n,
            row,
            pad: [0; 2],
        };
        let uniform = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(&params),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("reduce"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: coords.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: cell.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: best_hi.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: best_lo.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: best_idx.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 5,
                    resource: uniform.as_entire_binding(),
                },
            ],
        });
        let mut encoder = d.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("reduce"),
        });
        // One compute pass per phase: a pass boundary orders the storage writes.
        for pipeline in &self.passes {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("reduce"),
                timestamp_writes: None,
            });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(gx, gy, 1);
        }
        let [idx] = self.submit_and_read(encoder, [&best_idx])?;
        let mut extremes = vec![[0u32; 6]; cells.count];
        for (e, chunk) in extremes.iter_mut().zip(idx.chunks_exact(6)) {
            for (k, &v) in chunk.iter().enumerate() {
                if v >= n {
                    return Err(HullError::Gpu(format!(
                        "reduction left slot {k} of a cell empty"
                    )));
                }
                e[k] = v;
            }
        }
        Ok(finish_clustering(points, &cells.cell_of, &extremes))
    }
}

/// The bind group layout of a shader whose bindings are storage buffers (`read_only` per
/// binding, in order) followed by one uniform buffer, and a compute pipeline per entry point.
fn compute_pipelines<const N: usize>(
    device: &wgpu::Device,
    label: &str,
    source: &str,
    read_only: &[bool],
    entries: [&str; N],
) -> (wgpu::BindGroupLayout, [wgpu::ComputePipeline; N]) {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let buffer = |binding: usize, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
        binding: binding as u32,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    };
    let mut layout_entries: Vec<wgpu::BindGroupLayoutEntry> = read_only
        .iter()
        .enumerate()
        .map(|(k, &read_only)| buffer(k, wgpu::BufferBindingType::Storage { read_only }))
        .collect();
    layout_entries.push(buffer(read_only.len(), wgpu::BufferBindingType::Uniform));
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &layout_entries,
    });
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &[Some(&layout)],
        immediate_size: 0,
    });
    let pipelines = entries.map(|entry| {
        device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            cache: None,
        })
    });
    (layout, pipelines)
}

impl GpuContext {
    /// A 2D dispatch of `n` invocations in workgroups of 256: (x groups, y groups, invocations
    /// per row).
    pub(crate) fn dispatch_size(&self, n: u32) -> (u32, u32, u32) {
        let groups = n.div_ceil(WORKGROUP);
        let max_x = self.device.limits().max_compute_workgroups_per_dimension.max(1);
        let (gx, gy) = if groups <= max_x {
            (groups, 1)
        } else {
            (max_x, groups.div_ceil(max_x))
        };
        (gx, gy, gx * WORKGROUP)
    }

    /// Submits `encoder` after copying each of `buffers` (storage buffers of u32 with
    /// COPY_SRC) to a read-back buffer, waits, and returns their contents.
    pub(crate) fn submit_and_read<const N: usize>(
        &self,
        mut encoder: wgpu::CommandEncoder,
        buffers: [&wgpu::Buffer; N],
    ) -> Result<[Vec<u32>; N], HullError> {
        let d = &self.device;
        let readbacks: Vec<wgpu::Buffer> = buffers
            .iter()
            .map(|b| {
                let rb = d.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("readback"),
                    size: b.size(),
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                encoder.copy_buffer_to_buffer(b, 0, &rb, 0, b.size());
                rb
            })
            .collect();
        self.queue.submit([encoder.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        for (k, rb) in readbacks.iter().enumerate() {
            let tx = tx.clone();
            rb.slice(..).map_async(wgpu::MapMode::Read, move |r| {
                let _ = tx.send((k, r));
            });
        }
        drop(tx);
        d.poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        })
        .map_err(gpu_err)?;
        for _ in 0..N {
            let (_, r) = rx
                .recv()
                .map_err(|_| HullError::Gpu("buffer mapping was dropped".into()))?;
            r.map_err(gpu_err)?;
        }
        let mut out: [Vec<u32>; N] = std::array::from_fn(|_| Vec::new());
        for (o, rb) in out.iter_mut().zip(&readbacks) {
            let view = rb.slice(..).get_mapped_range().map_err(gpu_err)?;
            *o = bytemuck::cast_slice(&view).to_vec();
            drop(view);
            rb.unmap();
        }
        Ok(out)
    }
}

/// [`crate::try_padded_hull`] with the spatial-hash reduction and the apex search of its exact
/// hulls on the GPU (same guarantee; same vertices and volume).
pub fn try_padded_hull_gpu(
    gpu: &GpuContext,
    points: &[DVec3],
    params: &PaddingParams,
) -> Result<PaddedHull, HullError> {
    padded_hull_with(points, params, |p, cell| gpu.try_cluster(p, cell), |p| gpu.try_convex_hull(p))
}
