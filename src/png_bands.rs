//! 8-bit RGBA PNGs written band by band as the rows are shaded (docs/design.md §8), so
//! the whole image never has to be in memory, and compressed on every core: each band is
//! filtered (Up) and cut into pieces that are deflated independently, each ending in a
//! sync flush, so their concatenation is one valid zlib stream (as pigz does); the
//! stream's Adler-32 is combined from the pieces'. One IDAT chunk per band.

use std::io::Write;

use rayon::prelude::*;

/// A PNG being written: header out, bands in, [`PngBands::finish`] to close it.
pub struct PngBands<W: Write> {
    out: W,
    width: usize,
    height: usize,
    /// Bytes per pixel: 4 (RGBA) or 1 (palette index).
    bytes_per_pixel: usize,
    /// The last row written (the Up filter's reference for the next band).
    prev: Vec<u8>,
    adler: u32,
    rows: usize,
}

impl<W: Write> PngBands<W> {
    /// Starts a `width x height` RGBA8 PNG on `out` (signature, IHDR, zlib header).
    pub fn new(out: W, width: u32, height: u32) -> std::io::Result<PngBands<W>> {
        // 8 bits, colour type 6 (RGBA)
        Self::start(out, width, height, 6, &[])
    }

    /// Starts a `width x height` palette PNG on `out` whose rows hold one index a pixel
    /// into `palette` (at most 256 sRGB8 colours), with `alpha[k]` the opacity of entry k
    /// (entries past `alpha`'s end are opaque).
    pub fn new_indexed(
        out: W,
        width: u32,
        height: u32,
        palette: &[[u8; 3]],
        alpha: &[u8],
    ) -> std::io::Result<PngBands<W>> {
        if palette.is_empty() || palette.len() > 256 || alpha.len() > palette.len() {
            return Err(std::io::Error::other(format!(
                "a palette of {} colours and {} opacities",
                palette.len(),
                alpha.len()
            )));
        }
        let plte: Vec<u8> = palette.iter().flatten().copied().collect();
        Self::start(out, width, height, 3, &[(b"PLTE", &plte), (b"tRNS", alpha)])
    }

    /// Signature, IHDR of `colour_type` at 8 bits, the non-empty `extra` chunks, the zlib
    /// header.
    fn start(
        mut out: W,
        width: u32,
        height: u32,
        colour_type: u8,
        extra: &[(&[u8; 4], &[u8])],
    ) -> std::io::Result<PngBands<W>> {
        out.write_all(b"\x89PNG\r\n\x1a\n")?;
        let mut ihdr = Vec::with_capacity(13);
        ihdr.extend_from_slice(&width.to_be_bytes());
        ihdr.extend_from_slice(&height.to_be_bytes());
        // 8 bits, the colour type, deflate, adaptive filtering, no interlace
        ihdr.extend_from_slice(&[8, colour_type, 0, 0, 0]);
        chunk(&mut out, b"IHDR", &[&ihdr])?;
        for (name, data) in extra.iter().filter(|(_, d)| !d.is_empty()) {
            chunk(&mut out, name, &[data])?;
        }
        chunk(&mut out, b"IDAT", &[&ZLIB_HEADER])?;
        let bytes_per_pixel = if colour_type == 3 { 1 } else { 4 };
        Ok(PngBands {
            out,
            width: width as usize,
            height: height as usize,
            bytes_per_pixel,
            prev: vec![0; width as usize * bytes_per_pixel],
            adler: 1,
            rows: 0,
        })
    }

    /// Filters, compresses and writes the next rows (`width * 4` bytes each, or `width`
    /// indices for a palette image).
    pub fn write_rows(&mut self, rgba: &[u8]) -> std::io::Result<()> {
        let row = self.width * self.bytes_per_pixel;
        let rows = rgba.len() / row.max(1);
        if rgba.len() != rows * row || self.rows + rows > self.height {
            return Err(std::io::Error::other(format!(
                "{} bytes do not continue a {} x {} image",
                rgba.len(),
                self.width,
                self.height
            )));
        }
        if rows == 0 {
            return Ok(());
        }
        // pieces of whole rows, a few per core
        let per_piece = rows.div_ceil(4 * rayon::current_num_threads()).max(1);
        let pieces: Vec<(Vec<u8>, u32, usize)> = (0..rows.div_ceil(per_piece))
            .into_par_iter()
            .map(|p| {
                let (r0, r1) = (p * per_piece, ((p + 1) * per_piece).min(rows));
                let mut filtered = Vec::with_capacity((r1 - r0) * (row + 1));
                for r in r0..r1 {
                    let cur = &rgba[r * row..(r + 1) * row];
                    let up = if r == 0 {
                        &self.prev[..]
                    } else {
                        &rgba[(r - 1) * row..r * row]
                    };
                    filtered.push(2); // Up
                    filtered.extend(cur.iter().zip(up).map(|(c, u)| c.wrapping_sub(*u)));
                }
                (
                    deflate_sync(&filtered),
                    adler2::adler32_slice(&filtered),
                    filtered.len(),
                )
            })
            .collect();
        let mut parts: Vec<&[u8]> = Vec::with_capacity(pieces.len());
        for (z, a, len) in &pieces {
            self.adler = adler32_combine(self.adler, *a, *len as u64);
            parts.push(z);
        }
        chunk(&mut self.out, b"IDAT", &parts)?;
        self.prev.copy_from_slice(&rgba[(rows - 1) * row..]);
        self.rows += rows;
        Ok(())
    }

    /// Ends the zlib stream (a final empty block and the Adler-32) and the file; every
    /// row must have been written.
    pub fn finish(mut self) -> std::io::Result<W> {
        if self.rows != self.height {
            return Err(std::io::Error::other(format!(
                "{} of {} rows written",
                self.rows, self.height
            )));
        }
        // a final, empty fixed-Huffman block, then the checksum
        chunk(&mut self.out, b"IDAT", &[&[0x03, 0x00], &self.adler.to_be_bytes()])?;
        chunk(&mut self.out, b"IEND", &[])?;
        self.out.flush()?;
        Ok(self.out)
    }
}

/// The zlib stream's header (deflate, 32 KiB window, fastest level), the first IDAT.
const ZLIB_HEADER: [u8; 2] = [0x78, 0x01];

/// Raw deflate of `data` at the fast level, ending in a sync flush (byte-aligned, not
/// final): pieces made so concatenate into one stream.
fn deflate_sync(data: &[u8]) -> Vec<u8> {
    use flate2::{Compress, Compression, FlushCompress};
    let mut c = Compress::new(Compression::fast(), false);
    let mut out = Vec::with_capacity(data.len() / 4 + 1024);
    loop {
        let done = c.total_in() as usize;
        c.compress_vec(&data[done..], &mut out, FlushCompress::Sync)
            .expect("deflate into memory");
        // the flush is complete once all input is in and output space is left over
        if c.total_in() as usize == data.len() && out.len() < out.capacity() {
            return out;
        }
        out.reserve(out.capacity().max(1 << 16));
    }
}

/// Adler-32 of `a`'s data followed by `len2` bytes whose Adler-32 is `b` (zlib's
/// `adler32_combine`).
fn adler32_combine(a: u32, b: u32, len2: u64) -> u32 {
    const BASE: u64 = 65521;
    let rem = len2 % BASE;
    let mut sum1 = (a & 0xffff) as u64;
    let mut sum2 = (rem * sum1) % BASE;
    sum1 += (b & 0xffff) as u64 + BASE - 1;
    sum2 += ((a >> 16) & 0xffff) as u64 + ((b >> 16) & 0xffff) as u64 + BASE - rem;
    if sum1 >= BASE {
        sum1 -= BASE;
    }
    if sum1 >= BASE {
        sum1 -= BASE;
    }
    if sum2 >= BASE << 1 {
        sum2 -= BASE << 1;
    }
    if sum2 >= BASE {
        sum2 -= BASE;
    }
    (sum1 | (sum2 << 16)) as u32
}

/// Writes one PNG chunk of type `kind` whose data is `parts` concatenated.
fn chunk(out: &mut impl Write, kind: &[u8; 4], parts: &[&[u8]]) -> std::io::Result<()> {
    let len: usize = parts.iter().map(|p| p.len()).sum();
    let len = u32::try_from(len).map_err(|_| std::io::Error::other("PNG chunk over 4 GiB"))?;
    out.write_all(&len.to_be_bytes())?;
    out.write_all(kind)?;
    let mut crc = crc32fast::Hasher::new();
    crc.update(kind);
    for p in parts {
        out.write_all(p)?;
        crc.update(p);
    }
    out.write_all(&crc.finalize().to_be_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_palette_png_decodes_to_its_colours_and_opacities() {
        let (w, h) = (29u32, 41u32);
        let palette: Vec<[u8; 3]> = (0..200u32).map(|k| [k as u8, (k * 3) as u8, 255 - k as u8]).collect();
        let alpha = [0u8, 128];
        let idx: Vec<u8> = (0..w * h).map(|i| ((i * 7919) % 200) as u8).collect();
        let mut png = PngBands::new_indexed(Vec::new(), w, h, &palette, &alpha).unwrap();
        for rows in idx.chunks(7 * w as usize) {
            png.write_rows(rows).unwrap();
        }
        let img = image::load_from_memory_with_format(&png.finish().unwrap(), image::ImageFormat::Png)
            .unwrap()
            .to_rgba8();
        for (p, &k) in img.pixels().zip(&idx) {
            let [r, g, b] = palette[k as usize];
            let a = alpha.get(k as usize).copied().unwrap_or(255);
            assert_eq!(p.0, [r, g, b, a]);
        }
        assert!(PngBands::new_indexed(Vec::new(), w, h, &[[0; 3]; 257], &[]).is_err());
    }

    #[test]
    fn bands_make_a_png_that_decodes_to_the_same_pixels() {
        let (w, h) = (37u32, 53u32);
        let rgba: Vec<u8> = (0..w * h * 4).map(|i| ((i * 7919) % 251) as u8).collect();
        for band in [1usize, 5, 53] {
            let mut png = PngBands::new(Vec::new(), w, h).unwrap();
            for rows in rgba.chunks(band * w as usize * 4) {
                png.write_rows(rows).unwrap();
            }
            let bytes = png.finish().unwrap();
            let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png).unwrap();
            assert_eq!(img.to_rgba8().into_raw(), rgba, "bands of {band} rows");
        }
        let mut short = PngBands::new(Vec::new(), w, h).unwrap();
        short.write_rows(&rgba[..w as usize * 4]).unwrap();
        assert!(short.finish().is_err(), "missing rows are an error");
    }

    #[test]
    fn adler_of_pieces_combines_to_the_whole() {
        let data: Vec<u8> = (0..100_000u32).map(|i| (i % 253) as u8).collect();
        let (a, b) = data.split_at(31_337);
        let whole = adler2::adler32_slice(&data);
        let combined = adler32_combine(adler2::adler32_slice(a), adler2::adler32_slice(b), b.len() as u64);
        assert_eq!(whole, combined);
    }
}
