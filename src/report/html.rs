//! The report page: a small document model (sections of facts, tables, galleries, figures and
//! text) and its rendering into one self-contained HTML file. Pictures are embedded as data URIs
//! (large ones re-encoded as JPEG at most 1600 px wide), so the file can be mailed on its own.
//! Thumbnails open full size on click (a few lines of script, no external resources). When the
//! page has loaded it records, on the `<html>` element, how many of its pictures decoded
//! (`data-images="ok/total"`) and how many script or resource errors occurred (`data-errors`).
use anyhow::{Context, Result};
use base64::Engine as _;
use std::fmt::Write as _;
use std::path::Path;

/// A picture ready to embed.
#[derive(Clone, Debug)]
pub struct Figure {
    /// Caption (also the picture's alt text).
    pub caption: String,
    /// `data:` URI of the picture.
    pub uri: String,
}

/// One row of a table; `warn` highlights it (a view with warnings or an error).
#[derive(Clone, Debug)]
pub struct Row {
    pub cells: Vec<String>,
    pub warn: bool,
}

/// A piece of a section.
#[derive(Clone, Debug)]
pub enum Block {
    /// A paragraph.
    Text(String),
    /// A highlighted remark (warnings, missing pieces).
    Note(String),
    /// Label–value pairs.
    Facts(Vec<(String, String)>),
    /// A table with a header row.
    Table { head: Vec<String>, rows: Vec<Row> },
    /// Thumbnails that open full size on click.
    Gallery(Vec<Figure>),
    /// One picture shown large (also opens on click).
    Figure(Figure),
    /// Preformatted text (e.g. the case file).
    Code(String),
}

/// A titled part of the page.
#[derive(Clone, Debug)]
pub struct Section {
    pub heading: String,
    pub blocks: Vec<Block>,
}

/// The whole page.
#[derive(Clone, Debug)]
pub struct Page {
    pub title: String,
    /// One line under the title (what was reported, from where).
    pub subtitle: String,
    pub sections: Vec<Section>,
}

/// Pictures larger than this are re-encoded as JPEG.
const MAX_EMBED_BYTES: usize = 600_000;
/// Largest width of a re-encoded picture, px.
const MAX_WIDTH: u32 = 1600;

/// Escapes text for HTML element content and attribute values.
pub fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

fn data_uri(mime: &str, bytes: &[u8]) -> String {
    format!(
        "data:{mime};base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes)
    )
}

/// A picture in memory as a figure: PNG when small enough, else JPEG (downscaled if wide).
pub fn figure_of_image(caption: &str, img: &image::DynamicImage) -> Result<Figure> {
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .context("cannot encode a picture")?;
    if png.len() <= MAX_EMBED_BYTES {
        return Ok(Figure {
            caption: caption.into(),
            uri: data_uri("image/png", &png),
        });
    }
    let img = if img.width() > MAX_WIDTH {
        img.resize(MAX_WIDTH, u32::MAX, image::imageops::FilterType::Triangle)
    } else {
        img.clone()
    };
    let mut jpg = Vec::new();
    let rgb = image::DynamicImage::ImageRgb8(img.to_rgb8());
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpg, 88)
        .encode_image(&rgb)
        .context("cannot encode a picture")?;
    Ok(Figure {
        caption: caption.into(),
        uri: data_uri("image/jpeg", &jpg),
    })
}

/// A picture file as a figure (PNG or JPEG files small enough are embedded as they are).
pub fn figure_of_file(caption: &str, path: &Path) -> Result<Figure> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mime = match image::guess_format(&bytes) {
        Ok(image::ImageFormat::Png) => Some("image/png"),
        Ok(image::ImageFormat::Jpeg) => Some("image/jpeg"),
        _ => None,
    };
    match mime {
        Some(m) if bytes.len() <= MAX_EMBED_BYTES => Ok(Figure {
            caption: caption.into(),
            uri: data_uri(m, &bytes),
        }),
        _ => {
            let img = image::load_from_memory(&bytes)
                .with_context(|| format!("{}: not a picture", path.display()))?;
            figure_of_image(caption, &img)
        }
    }
}

const STYLE: &str = r#"
body { font-family: "DejaVu Sans", Helvetica, Arial, sans-serif; margin: 0 auto; max-width: 1200px; padding: 1em 2em 3em; color: #1d1d1f; background: #fff; }
header h1 { margin-bottom: 0.1em; }
.sub { color: #555; margin-top: 0; }
nav { margin: 0.8em 0 1.2em; font-size: 0.95em; }
nav a { margin-right: 1.2em; color: #0a58a8; }
section { border-top: 1px solid #ddd; padding-top: 0.4em; margin-top: 1.2em; }
h2 { font-size: 1.3em; }
.wide { overflow-x: auto; }
table { border-collapse: collapse; margin: 0.6em 0 1em; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; vertical-align: top; }
th { background: #f0f3f7; }
td:first-child, th:first-child, td.text { text-align: left; }
tr.warn td { background: #fff4d6; }
dl { display: grid; grid-template-columns: max-content auto; gap: 0.2em 1.2em; }
dt { font-weight: bold; } dd { margin: 0; }
.note { background: #fff4d6; border-left: 4px solid #e0a800; padding: 0.4em 0.8em; }
.gallery { display: flex; flex-wrap: wrap; gap: 12px; }
.gallery figure { margin: 0; width: 270px; }
figure img { width: 100%; border: 1px solid #ccc; cursor: zoom-in; background: #fafafa; }
figure.large { margin: 0.6em 0; max-width: 900px; }
figcaption { font-size: 0.85em; color: #444; }
pre { background: #f6f8fa; padding: 0.8em; overflow: auto; font-size: 0.85em; }
#lightbox { position: fixed; inset: 0; background: rgba(0,0,0,0.85); display: flex; align-items: center; justify-content: center; cursor: zoom-out; }
#lightbox[hidden] { display: none; }
#lightbox figure { margin: 0; max-width: 96vw; max-height: 94vh; text-align: center; }
#lightbox img { max-width: 96vw; max-height: 88vh; border: 0; cursor: zoom-out; }
#lightbox figcaption { color: #eee; }
"#;

/// Records errors from the start (in the head, before anything else can fail).
const HEAD_SCRIPT: &str = r#"
window.reposeErrors = [];
window.addEventListener('error', function (e) {
  window.reposeErrors.push(String(e.message || (e.target && e.target.tagName) || 'error'));
}, true);
"#;

/// The lightbox, and the self-check once the page has loaded.
const BODY_SCRIPT: &str = r#"
(function () {
  var box = document.getElementById('lightbox');
  var big = document.getElementById('lightbox-img');
  var cap = document.getElementById('lightbox-cap');
  var pictures = document.querySelectorAll('img.pic');
  pictures.forEach(function (img) {
    img.addEventListener('click', function () {
      big.src = img.src;
      big.alt = img.alt;
      cap.textContent = img.alt;
      box.hidden = false;
    });
  });
  function close() { box.hidden = true; }
  box.addEventListener('click', close);
  document.addEventListener('keydown', function (e) { if (e.key === 'Escape') { close(); } });
  window.addEventListener('load', function () {
    var ok = 0;
    pictures.forEach(function (img) { if (img.complete && img.naturalWidth > 0) { ok += 1; } });
    var root = document.documentElement;
    root.setAttribute('data-images', ok + '/' + pictures.length);
    root.setAttribute('data-errors', String(window.reposeErrors.length));
  });
})();
"#;

/// One `<figure>` (the picture opens full size on click; its caption is also its alt text).
fn figure_html(out: &mut String, f: &Figure, class: &str) {
    let _ = writeln!(
        out,
        "<figure{class}><img class=\"pic\" src=\"{}\" alt=\"{}\"><figcaption>{}</figcaption></figure>",
        f.uri,
        esc(&f.caption),
        esc(&f.caption)
    );
}

fn block_html(out: &mut String, b: &Block) {
    match b {
        Block::Text(t) => {
            let _ = writeln!(out, "<p>{}</p>", esc(t));
        }
        Block::Note(t) => {
            let _ = writeln!(out, "<p class=\"note\">{}</p>", esc(t));
        }
        Block::Facts(f) => {
            out.push_str("<dl>\n");
            for (k, v) in f {
                let _ = writeln!(out, "<dt>{}</dt><dd>{}</dd>", esc(k), esc(v));
            }
            out.push_str("</dl>\n");
        }
        Block::Table { head, rows } => {
            out.push_str("<div class=\"wide\"><table>\n<thead><tr>");
            for h in head {
                let _ = write!(out, "<th>{}</th>", esc(h));
            }
            out.push_str("</tr></thead>\n<tbody>\n");
            for r in rows {
                out.push_str(if r.warn {
                    "<tr class=\"warn\">"
                } else {
                    "<tr>"
                });
                for c in &r.cells {
                    // text cells (not numbers) read better left-aligned
                    let numeric = c
                        .trim_end_matches(" mm")
                        .trim_end_matches(['°', '%', ' '])
                        .trim_start_matches(['+', '-', '−'])
                        .chars()
                        .all(|ch| ch.is_ascii_digit() || ch == '.');
                    let class = if numeric { "" } else { " class=\"text\"" };
                    let _ = write!(out, "<td{class}>{}</td>", esc(c));
                }
                out.push_str("</tr>\n");
            }
            out.push_str("</tbody>\n</table></div>\n");
        }
        Block::Gallery(figs) => {
            out.push_str("<div class=\"gallery\">\n");
            for f in figs {
                figure_html(out, f, "");
            }
            out.push_str("</div>\n");
        }
        Block::Figure(f) => figure_html(out, f, " class=\"large\""),
        Block::Code(t) => {
            let _ = writeln!(out, "<pre>{}</pre>", esc(t));
        }
    }
}

/// The id of section `k` (for the navigation links).
fn section_id(k: usize) -> String {
    format!("s{}", k + 1)
}

/// The page as one HTML document.
pub fn render(page: &Page) -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<meta name=\"generator\" content=\"repose {}\">\n<title>{}</title>\n<style>{STYLE}</style>\n<script>{HEAD_SCRIPT}</script>\n</head>\n<body>\n<header><h1>{}</h1><p class=\"sub\">{}</p></header>\n<nav>",
        env!("CARGO_PKG_VERSION"),
        esc(&page.title),
        esc(&page.title),
        esc(&page.subtitle)
    );
    for (k, s) in page.sections.iter().enumerate() {
        let _ = write!(
            out,
            "<a href=\"#{}\">{}</a>",
            section_id(k),
            esc(&s.heading)
        );
    }
    out.push_str("</nav>\n");
    for (k, s) in page.sections.iter().enumerate() {
        let _ = writeln!(
            out,
            "<section id=\"{}\">\n<h2>{}</h2>",
            section_id(k),
            esc(&s.heading)
        );
        for b in &s.blocks {
            block_html(&mut out, b);
        }
        out.push_str("</section>\n");
    }
    let _ = write!(
        out,
        "<div id=\"lightbox\" hidden><figure><img id=\"lightbox-img\" alt=\"\"><figcaption id=\"lightbox-cap\"></figcaption></figure></div>\n<script>{BODY_SCRIPT}</script>\n</body>\n</html>\n"
    );
    out
}

/// Writes the page to `path` (through a temporary sibling and a rename).
pub fn write(page: &Page, path: &Path) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create the folder", dir.display()))?;
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "report.html".into());
    let tmp = path.with_file_name(format!(".{name}.partial"));
    std::fs::write(&tmp, render(page))
        .and_then(|_| std::fs::rename(&tmp, path))
        .with_context(|| format!("{}: cannot write the report", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped_and_pictures_are_data_uris() {
        let img = image::DynamicImage::ImageRgb8(image::RgbImage::from_pixel(
            4,
            3,
            image::Rgb([1, 2, 3]),
        ));
        let fig = figure_of_image("a <b> & \"c\"", &img).unwrap();
        assert!(fig.uri.starts_with("data:image/png;base64,"));
        let page = Page {
            title: "T<1>".into(),
            subtitle: "s".into(),
            sections: vec![Section {
                heading: "H".into(),
                blocks: vec![Block::Gallery(vec![fig]), Block::Code("x < y".into())],
            }],
        };
        let html = render(&page);
        assert!(html.contains("<title>T&lt;1&gt;</title>"));
        assert!(html.contains("alt=\"a &lt;b&gt; &amp; &quot;c&quot;\""));
        assert!(html.contains("<pre>x &lt; y</pre>"));
        assert!(!html.contains("src=\"http") && !html.contains("href=\"http"));
    }

    #[test]
    fn large_pictures_become_jpeg_at_most_1600_px_wide() {
        // noise does not compress: the PNG is far above the limit
        let mut s = 1u32;
        let img = image::RgbImage::from_fn(2400, 400, |_, _| {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            image::Rgb([(s >> 24) as u8, (s >> 16) as u8, (s >> 8) as u8])
        });
        let fig = figure_of_image("noise", &image::DynamicImage::ImageRgb8(img)).unwrap();
        assert!(fig.uri.starts_with("data:image/jpeg;base64,"));
        let b64 = fig.uri.split_once(',').unwrap().1;
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(b64)
            .unwrap();
        let back = image::load_from_memory(&bytes).unwrap();
        assert_eq!((back.width(), back.height()), (1600, 267));
    }
}
