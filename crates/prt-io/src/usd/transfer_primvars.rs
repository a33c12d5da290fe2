//! The transfer primvars of one baked mesh prim ([`TransferPrimvars`]): what both writers write
//! (in [`super::write::PrimTransfer`]) and what [`super::prt_read`] reads back (in
//! [`super::prt_read::PrtPrimvars`]). The values are [`Transfer`]s in memory layout; the USD
//! element layout of the contract ([`super::primvars`]) is [`Transfer::to_usd`] and
//! [`Transfer::from_usd`].

use super::primvars::Interpolation;
use prt_core::transfer::Transfer;

/// `primvars:prt:transfer`, `transferMatrix` and `transferError` of one prim, one point of each
/// per element (points for `vertex`, face-vertices for `faceVarying`).
#[derive(Debug, Clone, PartialEq)]
pub struct TransferPrimvars {
    /// Interpolation of all three primvars (the writer uses one for all).
    pub interpolation: Interpolation,
    /// Diffuse transfer vectors, 1 channel (`float[]`, grey) or 3 (`float3[]`, RGB).
    pub transfer: Transfer<f32>,
    /// Glossy matrices (1 or 3 channels).
    pub matrix: Option<Transfer<f32>>,
    /// One error figure per element.
    pub error: Option<Vec<f32>>,
}

impl TransferPrimvars {
    pub fn bands(&self) -> usize {
        self.transfer.bands()
    }

    /// 1 (grey) or 3 (RGB).
    pub fn channels(&self) -> usize {
        self.transfer.channels()
    }

    /// Number of elements (points for `vertex`, face-vertices for `faceVarying`).
    pub fn elements(&self) -> usize {
        self.transfer.points()
    }
}
