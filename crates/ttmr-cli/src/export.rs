//! PDF and PNG figures, converted from the SVG documents of [`crate::svg`] (`[output] figures`).
//!
//! The SVG stays the one drawing; usvg reads it, svg2pdf writes it as a PDF page with the text
//! kept as text (the font subset embedded) and resvg renders it to pixels. Text is set in the
//! font built into the binary, DejaVu Sans cut down to the characters the figures use
//! (fonts/DejaVuSans-ttmr.ttf, made by tools/fonts/subset-dejavu.sh), so the files are the same on
//! every machine whatever fonts it has. The converters are the CLI's default-on feature
//! `pdf-png`; a ttmr built without it refuses PDF and PNG before a run starts.

use std::path::Path;

use ttmr_core::scenario::{FigureFormat, FigureFormats};

use crate::error::CliError;
use crate::output::{self, write_atomic};

/// Whether this ttmr can write every format of `formats`: an input error before the run when a
/// format needs the feature it was built without.
pub fn check_available(formats: FigureFormats) -> Result<(), CliError> {
    match formats.iter().find(|&f| !available(f)) {
        None => Ok(()),
        Some(format) => Err(ttmr_core::Error::scenario(format!(
            "output.figures: `{}` figures need ttmr built with the CLI feature `pdf-png` \
             (on by default; this one was built with --no-default-features)",
            format.extension()
        ))
        .into()),
    }
}

/// Whether this build writes `format`.
fn available(format: FigureFormat) -> bool {
    format == FigureFormat::Svg || cfg!(feature = "pdf-png")
}

/// Writes each figure `(stem, svg)` into `dir` as `<stem>.svg`, `.pdf` and `.png`, as `formats`
/// asks (PNG at `dpi`), each atomically; a figure file of a format not asked for is removed, so
/// no file of an earlier run passes for this one's.
pub fn write_figures(
    dir: &Path,
    figures: &[(&str, String)],
    formats: FigureFormats,
    dpi: f64,
) -> Result<(), CliError> {
    for (stem, svg) in figures {
        for format in FigureFormat::ALL {
            let path = dir.join(format!("{stem}.{}", format.extension()));
            if !formats.contains(format) {
                output::remove_file(&path)?;
                continue;
            }
            let bytes = match format {
                FigureFormat::Svg => Ok(svg.as_bytes().to_vec()),
                FigureFormat::Pdf => convert::pdf(svg),
                FigureFormat::Png => convert::png(svg, dpi),
            }
            .map_err(|message| CliError::Write {
                path: path.clone(),
                source: std::io::Error::other(message),
            })?;
            write_atomic(&path, |w| w.write_all(&bytes))?;
        }
    }
    Ok(())
}

/// Without the feature: never called, as [`check_available`] refuses PDF and PNG first.
#[cfg(not(feature = "pdf-png"))]
mod convert {
    const MISSING: &str = "ttmr was built without the CLI feature `pdf-png`";

    pub fn pdf(_svg: &str) -> Result<Vec<u8>, String> {
        Err(MISSING.into())
    }

    pub fn png(_svg: &str, _dpi: f64) -> Result<Vec<u8>, String> {
        Err(MISSING.into())
    }
}

/// The converters (feature `pdf-png`).
#[cfg(feature = "pdf-png")]
mod convert {
    use std::sync::{Arc, OnceLock};

    use resvg::tiny_skia::{Pixmap, Transform};
    use resvg::usvg::{fontdb, Options, Tree};

    /// The figures' font: DejaVu Sans 2.37, subset (fonts/LICENSE).
    const FONT: &[u8] = include_bytes!("../fonts/DejaVuSans-ttmr.ttf");
    /// The font's family name, which the SVG's `sans-serif` maps to.
    const FONT_FAMILY: &str = "DejaVu Sans";
    /// CSS pixels per inch: an SVG length of 1 px is 1/96 in (SVG 1.1 §7.10).
    const CSS_PX_PER_INCH: f32 = 96.0;

    /// The font database with only the built-in font, made once.
    fn fonts() -> Arc<fontdb::Database> {
        static FONTS: OnceLock<Arc<fontdb::Database>> = OnceLock::new();
        FONTS
            .get_or_init(|| {
                let mut database = fontdb::Database::new();
                database.load_font_data(FONT.to_vec());
                database.set_sans_serif_family(FONT_FAMILY);
                Arc::new(database)
            })
            .clone()
    }

    /// The SVG document read as usvg's tree, its text laid out in the built-in font.
    fn tree(svg: &str) -> Result<Tree, String> {
        let options = Options {
            fontdb: fonts(),
            font_family: FONT_FAMILY.to_string(),
            ..Options::default()
        };
        Tree::from_str(svg, &options).map_err(|e| format!("the SVG figure could not be read: {e}"))
    }

    /// `svg` as a one-page PDF of the same physical size (1 px = 1/96 in, so a print figure
    /// `figure_width` wide is that wide on paper), its text selectable.
    pub fn pdf(svg: &str) -> Result<Vec<u8>, String> {
        let page = svg2pdf::PageOptions {
            dpi: CSS_PX_PER_INCH,
        };
        svg2pdf::to_pdf(&tree(svg)?, svg2pdf::ConversionOptions::default(), page)
            .map_err(|e| format!("the PDF could not be written: {e}"))
    }

    /// `svg` rendered as a PNG at `dpi` dots per inch of its size (1 px = 1/96 in).
    pub fn png(svg: &str, dpi: f64) -> Result<Vec<u8>, String> {
        let tree = tree(svg)?;
        let scale = dpi as f32 / CSS_PX_PER_INCH;
        let size = tree.size();
        let (width, height) = (
            (size.width() * scale).round().max(1.0) as u32,
            (size.height() * scale).round().max(1.0) as u32,
        );
        let mut pixmap = Pixmap::new(width, height)
            .ok_or_else(|| format!("a {width} × {height} px PNG is too large to render"))?;
        resvg::render(
            &tree,
            Transform::from_scale(scale, scale),
            &mut pixmap.as_mut(),
        );
        pixmap
            .encode_png()
            .map_err(|e| format!("the PNG could not be encoded: {e}"))
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        /// A 2 in × 1 in figure: white, with a black 0.5 in square at (0.5 in, 0.25 in) and a label.
        const SQUARE: &str =
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"192\" height=\"96\" \
        viewBox=\"0 0 192 96\" font-family=\"sans-serif\" font-size=\"12\">\
        <rect width=\"192\" height=\"96\" fill=\"white\"/>\
        <rect x=\"48\" y=\"24\" width=\"48\" height=\"48\" fill=\"black\"/>\
        <text x=\"120\" y=\"50\">Δθ τ̄_d 10⁻⁶ −1</text></svg>";

        fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
            let pixmap = Pixmap::decode_png(bytes).expect("a PNG");
            (pixmap.width(), pixmap.height(), pixmap.data().to_vec())
        }

        #[test]
        fn png_has_the_size_of_the_figure_at_the_resolution_asked_for() {
            let (width, height, rgba) = decode(&png(SQUARE, 300.0).unwrap());
            assert_eq!((width, height), (600, 300));
            let pixel = |x: u32, y: u32| &rgba[4 * (y * width + x) as usize..][..3];
            assert_eq!(pixel(225, 150), [0, 0, 0], "inside the square");
            assert_eq!(pixel(140, 150), [255, 255, 255], "left of the square");
            assert_eq!(pixel(225, 60), [255, 255, 255], "above the square");
            // The label is drawn: some pixels right of the square are dark.
            let dark = (320..590)
                .flat_map(|x| (100..170).map(move |y| (x, y)))
                .filter(|&(x, y)| pixel(x, y)[0] < 128)
                .count();
            assert!(dark > 100, "{dark} dark pixels where the label is");
        }

        #[test]
        fn pdf_page_has_the_physical_size_of_the_figure_and_embeds_the_font() {
            let bytes = pdf(SQUARE).unwrap();
            assert!(bytes.starts_with(b"%PDF-"));
            let text = String::from_utf8_lossy(&bytes);
            // 2 in × 1 in = 144 pt × 72 pt.
            assert!(
                text.contains("/MediaBox [0 0 144 72]"),
                "{}",
                &text[..600.min(text.len())]
            );
            assert!(text.contains("DejaVuSans"), "the font is named");
            assert!(text.contains("/FontFile2"), "and embedded");
        }

        #[test]
        fn the_layout_widths_of_svg_are_those_of_the_font_the_text_is_rendered_in() {
            // Text laid out by crate::svg::text_width ends where the rendered glyphs end (the
            // last glyph's side bearing aside), so legends and labels do not run into each other.
            for text in [
                "RMS 0.126 deg",
                "θ_n (trailer)",
                "±σ (noise given)",
                "Δθ_2 [deg]",
                "60 s",
            ] {
                let (x0, size) = (10.0, 40.0);
                let expected = crate::svg::text_width(text, size);
                let width = (x0 + expected + 40.0).ceil();
                let svg = format!(
                    "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"60\" \
                     font-family=\"sans-serif\"><rect width=\"{width}\" height=\"60\" fill=\"white\"/>\
                     <text x=\"{x0}\" y=\"45\" font-size=\"{size}\">{}</text></svg>",
                    crate::svg::escape(text)
                );
                let (w, h, rgba) = decode(&png(&svg, 96.0).unwrap());
                let inked = |x: u32| (0..h).any(|y| rgba[4 * (y * w + x) as usize] < 160);
                let right = (0..w).rev().find(|&x| inked(x)).unwrap() as f64 + 1.0;
                let end = x0 + expected;
                assert!(
                    right <= end + 1.0 && right >= end - 0.12 * size,
                    "`{text}`: glyphs end at {right} px, the layout width at {end} px"
                );
            }
        }

        #[test]
        fn a_broken_document_is_an_error_not_a_panic() {
            assert!(pdf("<svg").is_err());
            assert!(png("not svg", 300.0).is_err());
        }
    }
}
