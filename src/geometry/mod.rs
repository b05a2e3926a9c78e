//! Geometry shared by scene painting and the kernels: PLIC planes in a cell.

pub mod plic;
