//! The error estimate's parts that need their own rays: the noise of the bounce gather and the
//! discretisation bias of the gather mesh, measured at the error probes.

pub(crate) mod discretisation;
pub(crate) mod parts;
pub(crate) mod pooling;
pub(crate) mod propagated;
