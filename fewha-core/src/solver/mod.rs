//! The solver: the system operator M and right-hand side b in three executor phases, the
//! fused PCG of the paper's Algorithm 2, the removal of the pistons no sensor sees, the
//! least-squares fit and the scratch workspace they share.
//!
//! The solver works on the operator tables ([`crate::tables`]) and, for the PCG, the
//! preconditioner J handed to it; it knows nothing of the plan that keeps the two
//! ([`crate::plan`]) or of the reconstructor's step that runs it.

pub mod least_squares;
pub mod pcg;
pub mod piston;
pub mod row_blocks;
pub mod system;
pub mod vector;
pub mod workspace;
