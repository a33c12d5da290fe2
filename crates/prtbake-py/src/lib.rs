//! The `prtbake._prtbake` extension module behind the `prtbake` Python package
//! (`python/prtbake`, docs/python.md): SH math on numpy arrays ([`sh`]), probes ([`probe`]) and
//! bakes ([`bake`]) through the library code the CLI runs, with the GIL released and Ctrl-C
//! honoured during long work ([`run`]), errors as the `prtbake.BakeError` family ([`errors`]).
#![deny(unsafe_code)]

mod bake;
mod errors;
mod probe;
mod run;
mod sh;

use pyo3::prelude::*;

#[pymodule]
fn _prtbake(m: &Bound<'_, PyModule>) -> PyResult<()> {
    run::install();
    sh::register(m)?;
    m.add_function(wrap_pyfunction!(probe::probe_load, m)?)?;
    m.add_function(wrap_pyfunction!(probe::probe_from_image, m)?)?;
    m.add_class::<probe::ProbeImage>()?;
    m.add_function(wrap_pyfunction!(bake::bake, m)?)?;
    m.add_class::<bake::BakeResult>()?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    // The cargo features of this build: a CLI compared with it must have the same (`oiio`
    // decodes some DWAB texels differently from the exr crate, docs/python.md).
    let features: Vec<&str> = [
        ("embree", cfg!(feature = "embree")),
        ("oiio", cfg!(feature = "oiio")),
    ]
    .into_iter()
    .filter_map(|(n, on)| on.then_some(n))
    .collect();
    m.add("FEATURES", features)?;
    Ok(())
}
