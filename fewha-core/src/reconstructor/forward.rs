//! The forward model the reconstructor assumes for its mirrors: the slopes every sensor would
//! measure for given mirror commands, `Gamma P^DM a` ([`Plan::mirror_slopes`]), the same
//! operators the closed-loop step adds to the measured slopes (its pseudo-open-loop slopes).
//! A host compares it with its own interaction matrix (the sign, the axes, the gain of its
//! sensor model); one column per actuator is fewha's interaction matrix.

use crate::error::{Error, Field};
use crate::plan::Plan;

impl Plan<'_> {
    /// Elements of the scratch of [`Plan::mirror_slopes`]: the largest sensor's node grid.
    pub fn mirror_slopes_scratch_len(&self) -> usize {
        self.config().wfs.iter().map(|w| w.nodes() * w.nodes()).max().unwrap_or(0)
    }

    /// The slopes the model gives for the mirror commands `commands` (nm, all mirrors in
    /// order): `slopes = Gamma P^DM a` (nm, all sensors in order, each its x then its y
    /// slopes; 0 on inactive subapertures), serially, with `scratch` of
    /// [`Plan::mirror_slopes_scratch_len`] elements (its contents do not matter).
    ///
    /// # Errors
    ///
    /// [`Error::BufferLength`] for commands, slopes or scratch of the wrong length; nothing is
    /// written then.
    pub fn mirror_slopes(&self, commands: &[f32], slopes: &mut [f32], scratch: &mut [f32]) -> Result<(), Error> {
        let cfg = self.config();
        Error::check_len("commands", cfg.command_len(), commands.len())?;
        Error::check_len("slopes", cfg.slope_len(), slopes.len())?;
        Error::check_len("scratch", self.mirror_slopes_scratch_len(), scratch.len())?;
        for g in 0..cfg.wfs.len() {
            let offset = cfg.slope_offset(g);
            self.sensor_mirror_slopes(g, commands, &mut slopes[offset..offset + cfg.wfs[g].slope_len()], scratch)?;
        }
        Ok(())
    }

    /// [`Plan::mirror_slopes`] of sensor `g` alone: its `slopes` (of
    /// [`crate::config::Wfs::slope_len`] elements) for `commands`, with `scratch` of at least
    /// its node grid ([`Plan::mirror_slopes_scratch_len`] is enough).
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] for a sensor index out of range; [`Error::BufferLength`]
    /// for commands, slopes or scratch of the wrong length; nothing is written then.
    pub fn sensor_mirror_slopes(
        &self,
        g: usize,
        commands: &[f32],
        slopes: &mut [f32],
        scratch: &mut [f32],
    ) -> Result<(), Error> {
        let cfg = self.config();
        let Some(wfs) = cfg.wfs.get(g) else {
            return Err(Error::invalid(Field::of("mirror_slopes", "wfs"), "no such sensor"));
        };
        Error::check_len("commands", cfg.command_len(), commands.len())?;
        Error::check_len("slopes", wfs.slope_len(), slopes.len())?;
        let nodes = wfs.nodes() * wfs.nodes();
        if scratch.len() < nodes {
            return Err(Error::BufferLength { buffer: "scratch", expected: nodes, found: scratch.len() });
        }
        let operators = self.operators();
        let wavefront = &mut scratch[..nodes];
        for (m, dm) in cfg.dms.iter().enumerate() {
            let a = &commands[cfg.command_offset(m)..cfg.command_offset(m) + dm.len()];
            operators.mirror_propagation(g, m).apply(a, wavefront, m > 0);
        }
        operators.shack_hartmann(g).apply(wavefront, slopes);
        Ok(())
    }
}
