//! The GPU reconstructor: the plan's tables uploaded once, every vector resident on the
//! device, and per step one write of the slopes, one command buffer with the whole step, and
//! one read-back of the mirror commands and the status words.

use std::sync::mpsc;
use std::time::Duration;

use crate::device::Gpu;
use crate::program::{self, Dispatch, Kernel};
use crate::upload::{self, WorkLayout};
use crate::GpuError;
use fewha_core::internals::solver::pcg::Breakdown;
use fewha_core::{BadFrame, Frame, Layout, Plan, StepStatus};
use wgpu::util::DeviceExt;

/// Status words (`ST_*` in the kernels).
const STATUS_WORDS: usize = 8;
const NONE: u32 = u32::MAX;
/// The initial status of a step.
const STATUS_INIT: [u32; STATUS_WORDS] = [0, 0, 0, NONE, 0, 0, 0, 0];
/// How long a step may take on the device before it is reported as lost.
const STEP_TIMEOUT: Duration = Duration::from_secs(60);

/// FEWHA on a GPU: built from a core [`Plan`], stepped with the same slopes, giving the same
/// commands (bit for bit on lavapipe; within a stated bound elsewhere).
pub struct GpuReconstructor {
    gpu: Gpu,
    layout: Layout,
    work: WorkLayout,
    commands: (usize, usize),
    dispatches: Vec<Dispatch>,
    pipelines: Vec<wgpu::ComputePipeline>,
    bind_group: wgpu::BindGroup,
    params_stride: u64,
    work_buffer: wgpu::Buffer,
    status: wgpu::Buffer,
    readback: wgpu::Buffer,
}

impl GpuReconstructor {
    /// Uploads `plan` to `gpu` and compiles the kernels; the state starts at zero, as
    /// `fewha_core::State::new` does.
    pub fn new(gpu: Gpu, plan: &Plan) -> Result<Self, GpuError> {
        let up = upload::pack(plan);
        let dispatches = program::step(plan.config(), &up);
        let device = &gpu.device;
        let limits = device.limits();
        let bytes = |n: usize| (n * 4) as u64;
        for (what, size) in
            [("tables u32", bytes(up.tu.len())), ("tables f32", bytes(up.tf.len())), ("work", bytes(up.work.len))]
        {
            if size > limits.max_storage_buffer_binding_size || size > limits.max_buffer_size {
                return Err(GpuError::TooLarge { buffer: what, bytes: size });
            }
        }
        // Validation and allocation failures while building are returned as errors (wgpu's
        // default handler would panic).
        let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let memory = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC;
        let init = |label, contents: &[u8], usage| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents, usage })
        };
        let tu = init("fewha tables u32", bytemuck::cast_slice(&up.tu), wgpu::BufferUsages::STORAGE);
        let tf = init("fewha tables f32", bytemuck::cast_slice(&up.tf), wgpu::BufferUsages::STORAGE);
        let work_buffer = init("fewha work", bytemuck::cast_slice(&vec![0.0f32; up.work.len]), storage);
        let status = init("fewha status", bytemuck::cast_slice(&STATUS_INIT), storage);

        // Every dispatch's parameters at its own aligned slot of one uniform buffer.
        let stride = (limits.min_uniform_buffer_offset_alignment as u64).max(64);
        let mut params = vec![0u8; stride as usize * dispatches.len().max(1)];
        for (i, d) in dispatches.iter().enumerate() {
            let at = i * stride as usize;
            params[at..at + 64].copy_from_slice(bytemuck::cast_slice(&d.params));
        }
        let params_buffer = init("fewha params", &params, wgpu::BufferUsages::UNIFORM);

        let storage_entry = |binding, read_only| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let layout_entries = [
            storage_entry(0, true),
            storage_entry(1, true),
            storage_entry(2, false),
            storage_entry(3, false),
            wgpu::BindGroupLayoutEntry {
                binding: 4,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(64),
                },
                count: None,
            },
        ];
        let bind_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("fewha bindings"),
            entries: &layout_entries,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("fewha bindings"),
            layout: &bind_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: tu.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: tf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: work_buffer.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 3, resource: status.as_entire_binding() },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: &params_buffer,
                        offset: 0,
                        size: wgpu::BufferSize::new(64),
                    }),
                },
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("fewha"),
            bind_group_layouts: &[Some(&bind_layout)],
            immediate_size: 0,
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("fewha kernels"),
            source: wgpu::ShaderSource::Wgsl(include_str!("kernels.wgsl").into()),
        });
        let pipelines = Kernel::ALL
            .iter()
            .map(|k| {
                device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(k.entry()),
                    layout: Some(&pipeline_layout),
                    module: &module,
                    entry_point: Some(k.entry()),
                    compilation_options: Default::default(),
                    cache: None,
                })
            })
            .collect();
        let state_bytes = bytes(up.work.state_len);
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("fewha readback"),
            size: state_bytes + (STATUS_WORDS * 4) as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        if let Some(e) = pollster::block_on(memory.pop()) {
            return Err(GpuError::Device(format!("out of memory building the step: {e}")));
        }
        if let Some(e) = pollster::block_on(validation.pop()) {
            return Err(GpuError::Device(format!("building the step: {e}")));
        }
        let cfg = plan.config();
        Ok(Self {
            layout: *plan.layout(),
            commands: (up.work.a0, cfg.command_len()),
            work: up.work,
            dispatches,
            pipelines,
            bind_group,
            params_stride: stride,
            work_buffer,
            status,
            readback,
            gpu,
        })
    }

    /// The adapter in use.
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.gpu.info
    }

    /// Dispatches per step.
    pub fn dispatches_per_step(&self) -> usize {
        self.dispatches.len()
    }

    /// One time step with the slopes of `plan`'s configuration (the plan this reconstructor was
    /// built from): the commands are written to `commands` (the command layout), and, when
    /// `state` is given (length `plan.layout().state_len()`), the whole state is read back into it
    /// (c, r, b, a^(0), a^(-1), as the core's `State`).
    ///
    /// A frame with a non-finite slope on an active subaperture is rejected before anything is
    /// sent (the core's check); a PCG breakdown or a non-finite command is detected on the device
    /// and reported, the commands hold and the warm start is reset, as in the core.
    pub fn step(
        &mut self,
        plan: &Plan,
        slopes: &[f32],
        commands: &mut [f32],
        state: Option<&mut [f32]>,
    ) -> Result<StepStatus, GpuError> {
        if *plan.layout() != self.layout {
            return Err(GpuError::Core(fewha_core::Error::PlanMismatch { buffer: "gpu" }));
        }
        let cfg = plan.config();
        fewha_core::Error::check_len("slopes", cfg.slope_len(), slopes.len()).map_err(GpuError::Core)?;
        fewha_core::Error::check_len("commands", self.commands.1, commands.len()).map_err(GpuError::Core)?;
        if let Some(s) = &state {
            fewha_core::Error::check_len("state", self.work.state_len, s.len()).map_err(GpuError::Core)?;
        }
        if let Some(bad) = plan.check_slopes(slopes) {
            return Ok(StepStatus { iterations: 0, residual_norm: f32::NAN, frame: Frame::Bad(bad) });
        }

        let (device, queue) = (&self.gpu.device, &self.gpu.queue);
        queue.write_buffer(&self.work_buffer, (self.work.measured * 4) as u64, bytemuck::cast_slice(slopes));
        queue.write_buffer(&self.status, 0, bytemuck::cast_slice(&STATUS_INIT));
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("fewha step") });
        {
            let mut pass = encoder
                .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("fewha step"), timestamp_writes: None });
            for (i, d) in self.dispatches.iter().enumerate() {
                pass.set_pipeline(&self.pipelines[d.kernel as usize]);
                pass.set_bind_group(0, &self.bind_group, &[(i as u64 * self.params_stride) as u32]);
                pass.dispatch_workgroups(d.groups[0], d.groups[1], d.groups[2]);
            }
        }
        // Read back the state when asked (else only the commands), then the status words.
        let (from, count) = if state.is_some() { (0, self.work.state_len) } else { self.commands };
        let state_bytes = (count * 4) as u64;
        encoder.copy_buffer_to_buffer(&self.work_buffer, (from * 4) as u64, &self.readback, 0, state_bytes);
        encoder.copy_buffer_to_buffer(&self.status, 0, &self.readback, state_bytes, (STATUS_WORDS * 4) as u64);
        let submission = queue.submit([encoder.finish()]);

        let slice = self.readback.slice(..state_bytes + (STATUS_WORDS * 4) as u64);
        let (tx, rx) = mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        device
            .poll(wgpu::PollType::Wait { submission_index: Some(submission), timeout: Some(STEP_TIMEOUT) })
            .map_err(|e| GpuError::Device(format!("waiting for the step: {e}")))?;
        match rx.recv_timeout(STEP_TIMEOUT) {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(GpuError::Device(format!("mapping the read-back buffer: {e}"))),
            Err(_) => return Err(GpuError::Device("the read-back never completed".into())),
        }
        let words: [u32; STATUS_WORDS];
        {
            let data = slice.get_mapped_range().map_err(|e| GpuError::Device(format!("reading back: {e}")))?;
            let floats: &[f32] = bytemuck::cast_slice(&data[..state_bytes as usize]);
            match state {
                Some(s) => {
                    s.copy_from_slice(floats);
                    let (a0, n) = self.commands;
                    commands.copy_from_slice(&floats[a0..a0 + n]);
                }
                None => commands.copy_from_slice(floats),
            }
            let mut w = [0u32; STATUS_WORDS];
            w.copy_from_slice(bytemuck::cast_slice(&data[state_bytes as usize..]));
            words = w;
        }
        self.readback.unmap();
        Ok(status_of(words))
    }
}

/// The core's [`StepStatus`] from the status words.
fn status_of(st: [u32; STATUS_WORDS]) -> StepStatus {
    let iterations = st[4];
    if st[0] != 0 {
        let breakdown = if st[1] == 0 {
            Breakdown::NonFinite { iteration: st[2] }
        } else {
            Breakdown::NonPositive { iteration: st[2] }
        };
        return StepStatus { iterations, residual_norm: f32::NAN, frame: Frame::Bad(BadFrame::Breakdown(breakdown)) };
    }
    if st[3] != NONE {
        return StepStatus {
            iterations,
            residual_norm: f32::NAN,
            frame: Frame::Bad(BadFrame::NonFiniteCommand { index: st[3] }),
        };
    }
    StepStatus { iterations, residual_norm: f32::from_bits(st[5]), frame: Frame::Good }
}
