//! The GPU reconstructor: the plan's tables uploaded once, every vector resident on the
//! device, and per step one write of the slopes, one command buffer with the whole step, and
//! one read-back of the mirror commands and the status words.

use std::sync::mpsc;
use std::time::Duration;

use crate::abi::{self, binding, status, Kernel, ARG_WORDS};
use crate::device::Gpu;
use crate::program::{self, Dispatch};
use crate::upload::{self, CoreState, StepVectors, Upload};
use crate::GpuError;
use fewha_core::{BadFrame, Breakdown, Frame, Layout, Plan, Reconstruct, StepStatus};
use wgpu::util::DeviceExt;

/// Status words (`abi::status`).
const STATUS_WORDS: usize = status::WORDS;
/// The initial status of a step: all zero but no bad command.
const STATUS_INIT: [u32; STATUS_WORDS] = {
    let mut words = [0; STATUS_WORDS];
    words[status::BAD_COMMAND] = abi::NONE;
    words
};
/// Bytes of one dispatch's argument slot.
const ARG_BYTES: u64 = (ARG_WORDS * 4) as u64;
/// How long a step may take on the device before it is reported as lost.
const STEP_TIMEOUT: Duration = Duration::from_secs(60);

/// FEWHA on a GPU: built from a core [`Plan`], stepped with the same slopes, giving the same
/// commands (bit for bit on lavapipe; within a stated bound elsewhere).
pub struct GpuReconstructor {
    gpu: Gpu,
    layout: Layout,
    state: CoreState,
    work: StepVectors,
    commands: (usize, usize),
    dispatches: Vec<Dispatch>,
    pipelines: Vec<wgpu::ComputePipeline>,
    bind_group: wgpu::BindGroup,
    args_stride: u64,
    work_buffer: wgpu::Buffer,
    status: wgpu::Buffer,
    readback: wgpu::Buffer,
}

/// The device buffers of a reconstructor.
struct Buffers {
    tables_u32: wgpu::Buffer,
    tables_f32: wgpu::Buffer,
    work: wgpu::Buffer,
    status: wgpu::Buffer,
    args: wgpu::Buffer,
    readback: wgpu::Buffer,
}

fn bytes(elements: usize) -> u64 {
    (elements * 4) as u64
}

/// Every buffer within the adapter's limits, or which one is not.
fn check_limits(limits: &wgpu::Limits, up: &Upload) -> Result<(), GpuError> {
    let sizes = [("tables u32", bytes(up.tu.len())), ("tables f32", bytes(up.tf.len())), ("work", bytes(up.work_len))];
    for (buffer, size) in sizes {
        if size > limits.max_storage_buffer_binding_size || size > limits.max_buffer_size {
            return Err(GpuError::TooLarge { buffer, bytes: size });
        }
    }
    Ok(())
}

/// Every dispatch's arguments at its own aligned slot (`stride` bytes apart) of one buffer.
fn argument_slots(dispatches: &[Dispatch], stride: u64) -> Vec<u8> {
    let stride = stride as usize;
    let mut slots = vec![0u8; stride * dispatches.len().max(1)];
    for (i, d) in dispatches.iter().enumerate() {
        slots[i * stride..i * stride + ARG_BYTES as usize].copy_from_slice(bytemuck::cast_slice(&d.args));
    }
    slots
}

/// The tables, the zeroed work buffer, the status words, the argument slots and the read-back
/// buffer (room for the whole state and the status).
fn create_buffers(device: &wgpu::Device, up: &Upload, args: &[u8]) -> Buffers {
    let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC;
    let init = |label, contents: &[u8], usage| {
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents, usage })
    };
    Buffers {
        tables_u32: init("fewha tables u32", bytemuck::cast_slice(&up.tu), wgpu::BufferUsages::STORAGE),
        tables_f32: init("fewha tables f32", bytemuck::cast_slice(&up.tf), wgpu::BufferUsages::STORAGE),
        work: init("fewha work", bytemuck::cast_slice(&vec![0.0f32; up.work_len]), storage),
        status: init("fewha status", bytemuck::cast_slice(&STATUS_INIT), storage),
        args: init("fewha args", args, wgpu::BufferUsages::UNIFORM),
        readback: device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("fewha readback"),
            size: bytes(up.state.len) + bytes(STATUS_WORDS),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        }),
    }
}

/// The one bind-group layout of every kernel: the storage buffers of [`abi::BUFFERS`] and the
/// argument slot (a uniform at a dynamic offset).
fn bind_group_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let buffer = |binding, ty, has_dynamic_offset, min_binding_size| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset, min_binding_size },
        count: None,
    };
    let mut entries: Vec<_> = abi::BUFFERS
        .iter()
        .map(|b| buffer(b.binding, wgpu::BufferBindingType::Storage { read_only: b.read_only }, false, None))
        .collect();
    entries.push(buffer(binding::ARGS, wgpu::BufferBindingType::Uniform, true, wgpu::BufferSize::new(ARG_BYTES)));
    device
        .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some("fewha bindings"), entries: &entries })
}

/// The bind group of `buffers` (the argument slot at offset 0; each dispatch sets its own).
fn bind_group(device: &wgpu::Device, layout: &wgpu::BindGroupLayout, buffers: &Buffers) -> wgpu::BindGroup {
    fn whole(binding: u32, buffer: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
        wgpu::BindGroupEntry { binding, resource: buffer.as_entire_binding() }
    }
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("fewha bindings"),
        layout,
        entries: &[
            whole(binding::TABLES_U32, &buffers.tables_u32),
            whole(binding::TABLES_F32, &buffers.tables_f32),
            whole(binding::WORK, &buffers.work),
            whole(binding::STATUS, &buffers.status),
            wgpu::BindGroupEntry {
                binding: binding::ARGS,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &buffers.args,
                    offset: 0,
                    size: wgpu::BufferSize::new(ARG_BYTES),
                }),
            },
        ],
    })
}

/// One compute pipeline per kernel of [`Kernel::ALL`] (indexed by the kernel's discriminant),
/// all from one module of [`crate::shader::SOURCE`].
fn pipelines(device: &wgpu::Device, layout: &wgpu::BindGroupLayout) -> Vec<wgpu::ComputePipeline> {
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("fewha"),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("fewha kernels"),
        source: wgpu::ShaderSource::Wgsl(crate::shader::SOURCE.into()),
    });
    Kernel::ALL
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
        .collect()
}

/// Runs `build` with validation and out-of-memory error scopes, so that a failure while
/// building is an error (wgpu's default handler would panic).
fn scoped<T>(device: &wgpu::Device, build: impl FnOnce() -> T) -> Result<T, GpuError> {
    let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let memory = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let built = build();
    if let Some(e) = pollster::block_on(memory.pop()) {
        return Err(GpuError::Device(format!("out of memory building the step: {e}")));
    }
    if let Some(e) = pollster::block_on(validation.pop()) {
        return Err(GpuError::Device(format!("building the step: {e}")));
    }
    Ok(built)
}

impl GpuReconstructor {
    /// Uploads `plan` to `gpu` and compiles the kernels; the state starts at zero, as
    /// `fewha_core::State::new` does.
    pub fn new(gpu: Gpu, plan: &Plan) -> Result<Self, GpuError> {
        let up = upload::pack(plan);
        let dispatches = program::step(plan.config(), &up);
        let device = &gpu.device;
        let limits = device.limits();
        check_limits(&limits, &up)?;
        let args_stride = u64::from(limits.min_uniform_buffer_offset_alignment).max(ARG_BYTES);
        let (buffers, bind_group, pipelines) = scoped(device, || {
            let buffers = create_buffers(device, &up, &argument_slots(&dispatches, args_stride));
            let layout = bind_group_layout(device);
            let bind_group = bind_group(device, &layout, &buffers);
            (buffers, bind_group, pipelines(device, &layout))
        })?;
        Ok(Self {
            layout: *plan.layout(),
            commands: (up.state.a0, plan.config().command_len()),
            state: up.state,
            work: up.work,
            dispatches,
            pipelines,
            bind_group,
            args_stride,
            work_buffer: buffers.work,
            status: buffers.status,
            readback: buffers.readback,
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

    /// A cold start with flat mirrors: the state on the device is zeroed (as the core's
    /// `State::reset`).
    pub fn reset(&mut self) {
        let zeros = vec![0.0f32; self.state.len];
        self.gpu.queue.write_buffer(&self.work_buffer, 0, bytemuck::cast_slice(&zeros));
    }

    /// This reconstructor stepping `plan` (the plan it was built from) as a
    /// [`fewha_core::Reconstruct`], the shape of the core's `Reconstructor::on(exec)`: a loop
    /// written against the trait runs on the CPU or the GPU alike.
    pub fn on<'r, 'a>(&'r mut self, plan: &'r Plan<'a>) -> OnPlan<'r, 'a> {
        OnPlan { commands: vec![0.0; self.commands.1], reconstructor: self, plan }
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
            fewha_core::Error::check_len("state", self.state.len, s.len()).map_err(GpuError::Core)?;
        }
        if let Some(bad) = plan.check_slopes(slopes) {
            return Ok(StepStatus { iterations: 0, residual_norm: f32::NAN, frame: Frame::Bad(bad), stopped: None });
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
                pass.set_bind_group(0, &self.bind_group, &[(i as u64 * self.args_stride) as u32]);
                pass.dispatch_workgroups(d.groups[0], d.groups[1], d.groups[2]);
            }
        }
        // Read back the state when asked (else only the commands), then the status words.
        let (from, count) = if state.is_some() { (0, self.state.len) } else { self.commands };
        let state_bytes = (count * 4) as u64;
        encoder.copy_buffer_to_buffer(&self.work_buffer, (from * 4) as u64, &self.readback, 0, state_bytes);
        encoder.copy_buffer_to_buffer(&self.status, 0, &self.readback, state_bytes, bytes(STATUS_WORDS));
        let submission = queue.submit([encoder.finish()]);

        let slice = self.readback.slice(..state_bytes + bytes(STATUS_WORDS));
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

/// A [`GpuReconstructor`] bound to its plan ([`GpuReconstructor::on`]), with the latest
/// commands read back.
pub struct OnPlan<'r, 'a> {
    reconstructor: &'r mut GpuReconstructor,
    plan: &'r Plan<'a>,
    commands: Vec<f32>,
}

impl Reconstruct for OnPlan<'_, '_> {
    type Error = GpuError;

    fn step(&mut self, slopes: &[f32]) -> Result<StepStatus, GpuError> {
        self.reconstructor.step(self.plan, slopes, &mut self.commands, None)
    }

    fn commands(&self) -> &[f32] {
        &self.commands
    }

    fn reset(&mut self) {
        self.reconstructor.reset();
        self.commands.fill(0.0);
    }
}

/// The core's [`StepStatus`] from the status words.
fn status_of(st: [u32; STATUS_WORDS]) -> StepStatus {
    let iterations = st[status::ITERATIONS];
    if st[status::BROKEN] != 0 {
        let iteration = st[status::AT];
        let breakdown = if st[status::KIND] == 0 {
            Breakdown::NonFinite { iteration }
        } else {
            Breakdown::NonPositive { iteration }
        };
        return StepStatus {
            iterations,
            residual_norm: f32::NAN,
            frame: Frame::Bad(BadFrame::Breakdown(breakdown)),
            stopped: None,
        };
    }
    let bad = st[status::BAD_COMMAND];
    if bad != abi::NONE {
        return StepStatus {
            iterations,
            residual_norm: f32::NAN,
            frame: Frame::Bad(BadFrame::NonFiniteCommand { index: bad }),
            stopped: None,
        };
    }
    StepStatus { iterations, residual_norm: f32::from_bits(st[status::RESIDUAL]), frame: Frame::Good, stopped: None }
}
