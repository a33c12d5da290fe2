//! The per-point passes: each traces one point's rays and returns its estimate. `direct` (the
//! diffuse transfer and the point's bounce row), `glossy` (transfer matrices), `surface` (texels
//! and other surface points: a final gather over the solved transfer).

pub(crate) mod direct;
pub(crate) mod glossy;
pub(crate) mod surface;

use crate::bake::gather::mesh::GatherMesh;
use crate::bake::Bake;
use crate::sh::Evaluator64;
use crate::tracer::Tracer;

/// What every pass (and the error probes, which trace as a pass does) reads: the bake, the
/// tracer, the SH evaluator of the bake's bands and the gather mesh where bounce hits land.
#[derive(Clone, Copy)]
pub(crate) struct PassContext<'a> {
    pub bake: &'a Bake<'a>,
    pub tracer: &'a dyn Tracer,
    pub ev: &'a Evaluator64,
    pub gather: &'a GatherMesh,
}

impl<'a> PassContext<'a> {
    pub fn new(
        bake: &'a Bake<'a>,
        tracer: &'a dyn Tracer,
        ev: &'a Evaluator64,
        gather: &'a GatherMesh,
    ) -> Self {
        PassContext {
            bake,
            tracer,
            ev,
            gather,
        }
    }
}
