//! Heap-owned arenas for a reconstructor on a host: the five buffers of a
//! [`fewha_core::Layout`], allocated once, then lent to a [`Reconstructor`].

use fewha_core::{Buffers, Config, Error, Layout, Reconstructor};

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

impl Storage {
    /// Arenas of the sizes `config` needs.
    ///
    /// # Errors
    ///
    /// The layout's: a list beyond the core's capacities, a grid side beyond the largest.
    pub fn new(config: &Config) -> Result<Self, Error> {
        let layout = Layout::new(config)?;
        Ok(Self {
            f32s: vec![0.0; layout.plan_f32_len()],
            u32s: vec![0; layout.plan_u32_len()],
            u8s: vec![0; layout.plan_u8_len()],
            state: vec![0.0; layout.state_len()],
            scratch: vec![0.0; layout.scratch_len()],
        })
    }

    /// Builds the reconstructor of `config` in these arenas, with a fresh (zero) state.
    ///
    /// # Errors
    ///
    /// Those of [`Reconstructor::new`].
    pub fn build<'a>(&'a mut self, config: Config<'a>) -> Result<Reconstructor<'a>, Error> {
        let buffers = Buffers {
            plan_f32: &mut self.f32s,
            plan_u32: &mut self.u32s,
            plan_u8: &mut self.u8s,
            state: &mut self.state,
            scratch: &mut self.scratch,
        };
        Reconstructor::new(config, buffers)
    }
}
