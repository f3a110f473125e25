//! The forward model the reconstructor assumes for its mirrors: the slopes every sensor would
//! measure for given mirror commands, `Gamma P^DM a` ([`Plan::mirror_slopes`]), the same
//! operators the closed-loop step adds to the measured slopes (its pseudo-open-loop slopes).
//! A host compares it with its own interaction matrix (the sign, the axes, the gain of its
//! sensor model); one column per actuator is fewha's interaction matrix.

use crate::error::Error;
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
        let operators = self.operators();
        for (g, wfs) in cfg.wfs.iter().enumerate() {
            let wavefront = &mut scratch[..wfs.nodes() * wfs.nodes()];
            for (m, dm) in cfg.dms.iter().enumerate() {
                let a = &commands[cfg.command_offset(m)..cfg.command_offset(m) + dm.len()];
                operators.mirror_propagation(g, m).apply(a, wavefront, m > 0);
            }
            let offset = cfg.slope_offset(g);
            operators.shack_hartmann(g).apply(wavefront, &mut slopes[offset..offset + wfs.slope_len()]);
        }
        Ok(())
    }
}
