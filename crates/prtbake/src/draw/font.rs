//! Text in pictures: the Inconsolata font committed under `assets/fonts` (SIL Open Font License,
//! licence beside it), registered with plotters' `ab_glyph` backend, so no system font library
//! is needed. Every label and chart of the CLI asks for the family [`FAMILY`].

use crate::draw::image::Rgb8;
use plotters::prelude::*;

/// The label font: Inconsolata (SIL Open Font License 1.0), see `assets/fonts/Inconsolata-OFL.txt`.
const FONT: &[u8] = include_bytes!("../../assets/fonts/Inconsolata.otf");
/// The family every label asks for.
pub const FAMILY: &str = "sans-serif";

/// Registers [`FONT`] with plotters once (every plot in the CLI uses it).
pub fn register_font() -> Result<(), String> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err("the embedded font does not load".into())
    }
}

/// Draws black text labels `(x, y, text)` (top-left anchored, pixels) of `size` px on `img`.
pub fn draw_labels(img: &mut Rgb8, labels: &[(i32, i32, String)], size: f64) -> Result<(), String> {
    register_font()?;
    let (w, h) = (img.width as u32, img.height as u32);
    let root = BitMapBackend::with_buffer(&mut img.data, (w, h)).into_drawing_area();
    let style = TextStyle::from((FAMILY, size).into_font()).color(&BLACK);
    for (x, y, t) in labels {
        root.draw_text(t, &style, (*x, *y))
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}
