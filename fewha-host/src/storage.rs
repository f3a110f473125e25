//! Heap-owned arenas for a reconstructor on a host: the five buffers of a
//! [`fewha_core::Layout`], allocated once, then lent to a plan, a state and a step's scratch.

use fewha_core::{Config, Error, Layout, Plan, PlanStorage, State};

/// The arenas of one reconstructor.
#[derive(Clone, Debug, Default)]
pub struct Storage {
    /// Plan weights.
    pub f32s: Vec<f32>,
    /// Plan indices.
    pub u32s: Vec<u32>,
    /// Plan masks.
    pub u8s: Vec<u8>,
    /// Carried state.
    pub state: Vec<f32>,
    /// Step scratch.
    pub scratch: Vec<f32>,
}

/// A built reconstructor: the plan, its state and the step scratch, all borrowing a
/// [`Storage`].
pub struct Reconstructor<'a> {
    /// The plan.
    pub plan: Plan<'a>,
    /// The carried state.
    pub state: State<'a>,
    /// Scratch for each step.
    pub scratch: &'a mut [f32],
}

impl Storage {
    /// Arenas of the sizes `config` needs.
    pub fn new(config: &Config) -> Self {
        let layout = Layout::new(config);
        Self {
            f32s: vec![0.0; layout.plan_f32_len],
            u32s: vec![0; layout.plan_u32_len],
            u8s: vec![0; layout.plan_u8_len],
            state: vec![0.0; layout.state_len],
            scratch: vec![0.0; layout.scratch_len],
        }
    }

    /// Builds the plan of `config` in these arenas and a fresh (zero) state.
    pub fn build<'a>(&'a mut self, config: Config<'a>) -> Result<Reconstructor<'a>, Error> {
        let plan = Plan::new(
            config,
            PlanStorage { f32s: &mut self.f32s, u32s: &mut self.u32s, u8s: &mut self.u8s },
            &mut self.scratch,
        )?;
        let state = State::new(&plan, &mut self.state)?;
        Ok(Reconstructor { plan, state, scratch: &mut self.scratch })
    }
}
