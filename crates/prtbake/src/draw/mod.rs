//! Pictures for people, shared by `project`, `render`, `converge` and `plot`: tone mapping of
//! HDR radiance ([`tone`]), 8-bit images and panel resampling ([`image`]), heat maps
//! ([`heat`]), the embedded label font ([`font`]) and the PNG/OpenEXR encoders ([`encode`]).

pub mod encode;
pub mod font;
pub mod heat;
pub mod image;
pub mod tone;
