//! The solver: the system operator M and right-hand side b in three executor phases, the
//! fused PCG of the paper's Algorithm 2, and the scratch workspace they share.

pub mod least_squares;
pub mod pcg;
pub mod row_blocks;
pub mod system;
pub mod vector;
pub mod workspace;
