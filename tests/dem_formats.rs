//! Every DEM format read back from a file written here with known values.

use std::path::{Path, PathBuf};

use image::ImageEncoder;

use drape::raster::tiff_writer::{encode, TiffCompression, TiffSample, TiffSpec};
use drape::raster::{decode_with_chunk_reader, read_raster, GeoRef, ReadOptions, EARTH_RADIUS_M};

fn values(w: usize, h: usize) -> Vec<f64> {
    (0..w * h).map(|k| ((k * 37) % 1000) as f64 - 300.0).collect()
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn check_values(path: &Path, w: usize, h: usize, expect: &[f64], nodata: Option<f64>) {
    let r = read_raster(path, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((r.width, r.height), (w, h), "{}", path.display());
    for (k, (&got, &want)) in r.values.iter().zip(expect).enumerate() {
        if Some(want) == nodata {
            assert!(got.is_nan(), "{}: cell {k} should be nodata, got {got}", path.display());
        } else {
            assert_eq!(got as f64, want, "{}: cell {k}", path.display());
        }
    }
}

#[test]
fn geotiff_sample_types_layouts_and_compressions() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (45, 37);
    let v = values(w, h);
    let mut n = 0;
    for sample in [TiffSample::I16, TiffSample::U16, TiffSample::I32, TiffSample::F32] {
        let vals: Vec<f64> = if sample == TiffSample::U16 {
            v.iter().map(|x| x + 300.0).collect()
        } else {
            v.clone()
        };
        for tile in [None, Some(16)] {
            for compression in [TiffCompression::None, TiffCompression::Lzw, TiffCompression::Deflate] {
                for predictor in [false, true] {
                    let spec = TiffSpec {
                        sample,
                        compression,
                        tile,
                        rows_per_strip: 7,
                        predictor,
                        ..TiffSpec::default()
                    };
                    let bytes = encode(w, h, &vals, &spec);
                    let name = format!("t{n}.tif");
                    n += 1;
                    let path = write(dir.path(), &name, &bytes);
                    check_values(&path, w, h, &vals, None);
                    // drape's own chunk decoder (the fallback) agrees with the tiff crate
                    let manual = decode_with_chunk_reader(&path, &bytes).unwrap();
                    let direct = read_raster(&path, &ReadOptions::default()).unwrap().values;
                    assert_eq!(
                        manual, direct,
                        "{sample:?} {tile:?} {compression:?} predictor {predictor}"
                    );
                }
            }
        }
    }
}

#[test]
fn tiled_lzw_16px_with_nodata_and_georeference() {
    // docs/design.md §11: tiff 0.11.3 fails on some LZW files with small tiles; drape must read them.
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (70, 53);
    let mut v = values(w, h);
    for (k, x) in v.iter_mut().enumerate() {
        if k % 7 == 0 || (k / w) > 40 {
            *x = -32768.0;
        }
    }
    let spec = TiffSpec {
        sample: TiffSample::I16,
        compression: TiffCompression::Lzw,
        tile: Some(16),
        predictor: true,
        georef: Some((-84.5, 36.75, 1.0 / 1200.0, 1.0 / 1200.0, true)),
        nodata: Some("-32768".into()),
        ..TiffSpec::default()
    };
    let path = write(dir.path(), "lzw16.tif", &encode(w, h, &v, &spec));
    check_values(&path, w, h, &v, Some(-32768.0));
    let r = read_raster(&path, &ReadOptions::default()).unwrap();
    let g = r.georef.expect("georeferenced");
    assert!(g.geographic);
    assert!((g.west + 84.5).abs() < 1e-12 && (g.north - 36.75).abs() < 1e-12);
    // 3 arc-second cells at the centre latitude, in metres
    let (dx, dy) = g.cell_size_m(h);
    let lat = (36.75 - 0.5 * h as f64 / 1200.0_f64).to_radians();
    let m = EARTH_RADIUS_M * std::f64::consts::PI / 180.0 / 1200.0;
    assert!((dx - m * lat.cos()).abs() < 1e-6 && (dy - m).abs() < 1e-6, "{dx} {dy}");
}

#[test]
fn float_nodata_sentinel_and_projected_georef() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (8, 6);
    let mut v = values(w, h);
    v[3] = -3.4028230607370965e38;
    v[10] = f64::NAN;
    let spec = TiffSpec {
        sample: TiffSample::F32,
        georef: Some((500000.0, 4100000.0, 30.0, 30.0, false)),
        nodata: Some("-3.4028229999999999e+038".into()),
        ..TiffSpec::default()
    };
    let path = write(dir.path(), "f.tif", &encode(w, h, &v, &spec));
    let r = read_raster(&path, &ReadOptions::default()).unwrap();
    assert!(r.values[3].is_nan() && r.values[10].is_nan());
    assert_eq!(r.values[0] as f64, v[0]);
    assert_eq!(r.georef.unwrap().cell_size_m(h), (30.0, 30.0));
}

#[test]
fn esri_ascii_grid() {
    let dir = tempfile::tempdir().unwrap();
    let text = "ncols 4\nnrows 3\nxllcenter 1000\nyllcenter 2000\ncellsize 10\nNODATA_value -9999\n\
                1 2 3 4\n5 -9999 7 8\n9 10 11 12.5\n";
    let path = write(dir.path(), "g.asc", text.as_bytes());
    let r = read_raster(&path, &ReadOptions::default()).unwrap();
    assert_eq!((r.width, r.height), (4, 3));
    assert_eq!(r.values[0], 1.0);
    assert!(r.values[5].is_nan());
    assert_eq!(r.values[11], 12.5);
    let g = r.georef.unwrap();
    assert_eq!(
        g,
        GeoRef {
            west: 995.0,
            north: 2025.0,
            dx: 10.0,
            dy: 10.0,
            geographic: false,
            ground_scale: 1.0,
        }
    );
}

#[test]
fn srtm_hgt_tile() {
    let dir = tempfile::tempdir().unwrap();
    let n = 31; // a small square tile; real ones are 1201 or 3601
    let mut bytes = Vec::new();
    for k in 0..n * n {
        let v: i16 = if k == 5 { -32768 } else { (k as i16) - 100 };
        bytes.extend_from_slice(&v.to_be_bytes());
    }
    let path = write(dir.path(), "S12W077.hgt", &bytes);
    let r = read_raster(&path, &ReadOptions::default()).unwrap();
    assert_eq!((r.width, r.height), (n, n));
    assert_eq!(r.values[0], -100.0);
    assert!(r.values[5].is_nan());
    assert_eq!(r.values[n * n - 1], (n * n - 1) as f32 - 100.0);
    let g = r.georef.unwrap();
    let cell = 1.0 / (n - 1) as f64;
    assert!((g.west - (-77.0 - cell / 2.0)).abs() < 1e-12);
    assert!((g.north - (-11.0 + cell / 2.0)).abs() < 1e-12);
    assert!(g.geographic);
    // a renamed tile cannot be placed
    let bad = write(dir.path(), "tile.hgt", &bytes);
    assert!(read_raster(&bad, &ReadOptions::default())
        .unwrap_err()
        .to_string()
        .contains("N36W085"));
}

#[test]
fn grayscale_png_8_and_16_bit() {
    let dir = tempfile::tempdir().unwrap();
    let g8 = image::GrayImage::from_fn(5, 4, |x, y| image::Luma([(x * 10 + y) as u8]));
    let p8 = dir.path().join("h8.png");
    g8.save(&p8).unwrap();
    let opts = ReadOptions {
        elevation_scale: Some(2.0),
        elevation_offset: Some(-5.0),
        ..ReadOptions::default()
    };
    let r = read_raster(&p8, &opts).unwrap();
    assert_eq!((r.width, r.height), (5, 4));
    assert_eq!(r.values[0], -5.0);
    assert_eq!(r.values[5 + 3], -5.0 + 2.0 * 31.0); // x = 3, y = 1
    let g16 =
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(3, 3, |x, y| image::Luma([(x * 20000 + y) as u16]));
    let p16 = dir.path().join("h16.png");
    g16.save(&p16).unwrap();
    let r = read_raster(&p16, &ReadOptions::default()).unwrap();
    assert_eq!(r.values[2], 40000.0);
    // colour PNGs are not heightmaps
    let rgb = image::RgbImage::new(3, 3);
    let prgb = dir.path().join("c.png");
    rgb.save(&prgb).unwrap();
    let e = read_raster(&prgb, &ReadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("not grayscale"), "{e}");
    // transparent pixels are holes
    let ga = image::GrayAlphaImage::from_fn(2, 1, |x, _| image::LumaA([7, if x == 0 { 0 } else { 255 }]));
    let pa = dir.path().join("ha.png");
    ga.save(&pa).unwrap();
    let r = read_raster(&pa, &ReadOptions::default()).unwrap();
    assert!(r.values[0].is_nan() && r.values[1] == 7.0, "{:?}", r.values);
}

/// A 16-bit PNG whose pixels take more than the image crate's default 512 MiB (16500² is
/// 545 MB) is inside the memory budget, so it is read: the decoder's limit is the budget.
#[test]
fn a_png_past_the_image_crates_default_limit_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let side = 16500u32;
    let g = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(side, side, |x, y| {
        image::Luma([((x + y) % 65536) as u16])
    });
    let p = dir.path().join("big.png");
    image::codecs::png::PngEncoder::new_with_quality(
        std::io::BufWriter::new(std::fs::File::create(&p).unwrap()),
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Sub,
    )
    .write_image(
        g.as_raw()
            .iter()
            .flat_map(|v| v.to_ne_bytes())
            .collect::<Vec<u8>>()
            .as_slice(),
        side,
        side,
        image::ExtendedColorType::L16,
    )
    .unwrap();
    drop(g);
    let r = read_raster(&p, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((r.width, r.height), (side as usize, side as usize));
    assert_eq!(r.values[side as usize * 3 + 5], 8.0);
}

#[test]
fn broken_rasters_are_refused_with_the_file_named() {
    let dir = tempfile::tempdir().unwrap();
    let good = encode(
        20,
        20,
        &values(20, 20),
        &TiffSpec {
            compression: TiffCompression::Deflate,
            ..TiffSpec::default()
        },
    );
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("trunc.tif", good[..good.len() / 3].to_vec(), ""),
        ("magic.tif", b"PK\x03\x04 not a tiff at all".to_vec(), "bad magic"),
        ("empty.tif", Vec::new(), "empty"),
        (
            "trunc.asc",
            b"ncols 4\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3".to_vec(),
            "truncated",
        ),
        (
            "bad.asc",
            b"ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 x 4".to_vec(),
            "not a number",
        ),
        ("N10E010.hgt", vec![0u8; 1201 * 1201 * 2 - 2], "square"),
        (
            "allnodata.asc",
            b"ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\nnodata_value 0\n0 0 0 0".to_vec(),
            "no valid cell",
        ),
        (
            "huge.asc",
            b"ncols 100000\nnrows 100000\nxllcorner 0\nyllcorner 0\ncellsize 1\n1".to_vec(),
            "limit",
        ),
        ("fake.png", b"\x89PNG\r\n\x1a\nbroken".to_vec(), "PNG"),
    ];
    for (name, bytes, needle) in cases {
        let p = write(dir.path(), name, &bytes);
        let e = read_raster(&p, &ReadOptions::default()).expect_err(name).to_string();
        assert!(e.contains(name), "error names the file: {e}");
        assert!(e.contains(needle), "{name}: {e}");
    }
}

#[test]
fn gdal_written_geotiffs() {
    // Written by GDAL 3.6 itself (tools/make_gdal_fixtures.py): 16 px LZW tiles with
    // predictor 2 and half nodata, float predictor 3 (Deflate tiles and LZW strips),
    // PixelIsPoint, ZSTD, two bands (pixel- and band-interleaved: the first band is
    // read). The .f32 beside each holds GDAL's own reading of the cells.
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let mut n = 0;
    for e in std::fs::read_dir(&data).unwrap().flatten() {
        let p = e.path();
        let gdal_fixture = p.file_name().is_some_and(|n| n.to_string_lossy().starts_with("gdal_"));
        if p.extension().is_none_or(|x| x != "tif") || !gdal_fixture {
            continue;
        }
        n += 1;
        let raw = std::fs::read(p.with_extension("f32")).unwrap();
        let expect: Vec<f32> = raw
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let r = read_raster(&p, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(r.width * r.height, expect.len());
        let mut holes = 0;
        for (k, (a, b)) in r.values.iter().zip(&expect).enumerate() {
            if b.is_nan() {
                assert!(a.is_nan(), "{}: cell {k} should be nodata, got {a}", p.display());
                holes += 1;
            } else {
                assert_eq!(a, b, "{}: cell {k}", p.display());
            }
        }
        let name = p.file_name().unwrap().to_string_lossy();
        if name.contains("i16") || name.contains("f32") {
            assert!(holes > 1000, "{name}: half nodata, found {holes}");
        }
        let g = r.georef.unwrap();
        assert!(g.geographic, "{name}");
        let (west, north) = if r.width == 403 {
            (-84.41375, 36.732_916_666_666_67)
        } else {
            (-84.31375, 36.649_583_333_333_33)
        };
        assert!((g.west - west).abs() < 1e-9, "{name}: west {}", g.west);
        assert!((g.north - north).abs() < 1e-9, "{name}: north {}", g.north);
        assert!((g.dx - 1.0 / 1200.0).abs() < 1e-12);
    }
    assert_eq!(n, 7);
}

#[test]
fn the_tiff_crate_lzw_bug_is_worked_around() {
    // tiff 0.11.3 rejects this valid GDAL file; drape decodes its chunks itself.
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/gdal_i16_tiled16_lzw_pred2.tif");
    let mut dec = tiff::decoder::Decoder::new(std::io::Cursor::new(std::fs::read(&p).unwrap())).unwrap();
    match dec.read_image() {
        Err(e) => eprintln!("tiff crate still fails on the 16 px LZW tiles: {e}"),
        Ok(_) => eprintln!("note: the tiff crate now reads the 16 px LZW tiles itself"),
    }
    let r = read_raster(&p, &ReadOptions::default()).unwrap();
    assert_eq!((r.width, r.height), (403, 344));
    assert_eq!(r.values[0], 483.0, "north-west corner of the Jacksboro DEM");
}

/// Deterministic xorshift for the mutation test.
fn next(state: &mut u64) -> u64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    *state
}

#[test]
fn mutated_and_truncated_files_never_panic() {
    use drape::raster::read_raster_bytes;
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let tiled = encode(
        40,
        30,
        &values(40, 30),
        &TiffSpec {
            compression: TiffCompression::Lzw,
            tile: Some(16),
            predictor: true,
            sample: TiffSample::I16,
            ..TiffSpec::default()
        },
    );
    let inputs: Vec<(&str, Vec<u8>)> = vec![
        ("m.tif", tiled),
        (
            "m2.tif",
            std::fs::read(data.join("tests/data/gdal_f32_tiled32_deflate_pred3.tif")).unwrap(),
        ),
        (
            "m.asc",
            b"ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\nNODATA_value -1\n1 2 3\n4 -1 6\n".to_vec(),
        ),
        ("m.png", std::fs::read(data.join("scenes/data/flat.png")).unwrap()),
        ("N01E001.hgt", vec![1u8; 2 * 9]),
    ];
    let mut rng = 0x9E37_79B9_7F4A_7C15u64;
    for (name, bytes) in &inputs {
        let path = Path::new(name);
        for len in (0..bytes.len()).step_by((bytes.len() / 97).max(1)) {
            let r = std::panic::catch_unwind(|| read_raster_bytes(path, &bytes[..len], &ReadOptions::default()));
            assert!(r.is_ok(), "{name} truncated to {len} bytes panicked");
        }
        for _ in 0..400 {
            let mut b = bytes.clone();
            for _ in 0..1 + next(&mut rng) % 4 {
                let at = (next(&mut rng) % b.len() as u64) as usize;
                b[at] = next(&mut rng) as u8;
            }
            let r = std::panic::catch_unwind(|| read_raster_bytes(path, &b, &ReadOptions::default()));
            assert!(r.is_ok(), "{name} with mutated bytes panicked");
            if let Ok(Ok(raster)) = r {
                assert!(raster.values.iter().all(|v| v.is_nan() || v.is_finite()));
            }
        }
    }
}

#[test]
fn web_mercator_cells_are_scaled_to_ground_metres() {
    // The Jacksboro DEM warped by GDAL to EPSG:3857 (600 "metre" cells): on the ground it
    // must still span about 29.98 x 31.88 km, as the geographic original does.
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/webmercator.tif");
    let r = read_raster(&p, &ReadOptions::default()).unwrap();
    let g = r.georef.unwrap();
    assert!(
        !g.geographic && (g.ground_scale - 36.59f64.to_radians().cos()).abs() < 0.01,
        "{}",
        g.ground_scale
    );
    let (dx, dy) = g.cell_size_m(r.height);
    let (w, h) = (dx * r.width as f64, dy * r.height as f64);
    assert!(
        (w / 29_975.0 - 1.0).abs() < 0.03 && (h / 31_876.0 - 1.0).abs() < 0.03,
        "{w} x {h}"
    );
}

/// Found by fuzzing (tools/fuzz.sh, the geotiff target's one slow unit): a 4 KB LZW
/// GeoTIFF, 70 x 53 cells, that declares 16 385 planar samples a pixel (gdalinfo lists
/// 16 385 bands). Band 1 is read; the other bands' tags cost work linear in their count,
/// so the whole read stays bounded (0.7 s in the instrumented build; flagged as slow at
/// 10 s only with the other core busy).
#[test]
fn a_tiff_declaring_16385_planar_bands_reads_band_one_in_bounded_time() {
    let path = crate::util::repo().join("tests/data/fuzz/16385_planar_bands.tif");
    let started = std::time::Instant::now();
    let r = read_raster(&path, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((r.width, r.height), (70, 53));
    assert!(r.values.iter().any(|v| v.is_finite()));
    // a bound against a hang, not a speed claim: the release read takes about 0.1 s
    assert!(started.elapsed().as_secs_f64() < 10.0, "{:?}", started.elapsed());
}

/// 64-bit values past single precision (±1e300, ±1e-300) are read in the power-of-ten unit
/// their largest magnitude picks, from every reader (strips and tiles, plain and Deflate
/// with the floating-point predictor through GDAL's fixture, ASCII grids): all cells keep
/// their data, nodata stays nodata, and a layer made of them renders with its unit noted;
/// a DEM of such elevations is refused naming the file.
#[test]
fn float64_values_past_single_precision_keep_their_data() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (40, 30);
    let shape: Vec<f64> = (0..w * h)
        .map(|k| ((k % w) as f64 * 0.3).sin() * ((k / w) as f64 * 0.2).cos())
        .collect();
    for (scale, unit) in [(1e300, 1e299), (-3e-300, 1e-300)] {
        let mut v: Vec<f64> = shape.iter().map(|x| x * scale).collect();
        v[7] = -9999.0;
        for tile in [None, Some(16)] {
            for compression in [TiffCompression::None, TiffCompression::Deflate] {
                let spec = TiffSpec {
                    sample: TiffSample::F64,
                    compression,
                    tile,
                    nodata: Some("-9999".into()),
                    ..Default::default()
                };
                let p = write(dir.path(), "big.tif", &encode(w, h, &v, &spec));
                let r = read_raster(&p, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
                assert_eq!(r.unit, unit, "{scale} {tile:?} {compression:?}");
                assert!(r.values[7].is_nan(), "nodata stays nodata");
                for (k, (&got, &want)) in r.values.iter().zip(&v).enumerate().filter(|&(k, _)| k != 7) {
                    let back = got as f64 * r.unit;
                    assert!(
                        (back - want).abs() <= 1e-6 * scale.abs(),
                        "{scale} {tile:?} {compression:?}: cell {k} {back:e} for {want:e}"
                    );
                }
            }
        }
    }
    // the same through an ASCII grid
    let mut asc = format!("ncols {w}\nnrows {h}\nxllcorner 0\nyllcorner 0\ncellsize 10\n");
    for j in 0..h {
        let row: Vec<String> = (0..w).map(|i| format!("{:e}", shape[j * w + i] * 1e300)).collect();
        asc += &(row.join(" ") + "\n");
    }
    let p = write(dir.path(), "big.asc", asc.as_bytes());
    let r = read_raster(&p, &ReadOptions::default()).unwrap();
    assert_eq!(r.unit, 1e299);
    assert!(r.values.iter().all(|v| v.is_finite()));
    // ordinary values are read as they are
    let p = write(
        dir.path(),
        "plain.tif",
        &encode(
            w,
            h,
            &shape,
            &TiffSpec {
                sample: TiffSample::F64,
                ..Default::default()
            },
        ),
    );
    assert_eq!(read_raster(&p, &ReadOptions::default()).unwrap().unit, 1.0);

    // a layer of them over a DEM (both without georeference: the layer is stretched over
    // it): every texel has data, the unit noted
    let georef = None;
    let dem: Vec<f64> = (0..w * h)
        .map(|k| 100.0 + (k % w) as f64 + 0.5 * (k / w) as f64)
        .collect();
    std::fs::write(
        dir.path().join("dem.tif"),
        encode(
            w,
            h,
            &dem,
            &TiffSpec {
                georef,
                ..Default::default()
            },
        ),
    )
    .unwrap();
    let big: Vec<f64> = shape.iter().map(|x| x * 1e300).collect();
    std::fs::write(
        dir.path().join("layer.tif"),
        encode(
            w,
            h,
            &big,
            &TiffSpec {
                sample: TiffSample::F64,
                georef,
                ..Default::default()
            },
        ),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("scene.toml"),
        "[surface]\ndem = \"dem.tif\"\ncell_size = 10.0\n[[layers]]\nsource = \"raster\"\npath = \"layer.tif\"\nsigma = 25.0\n",
    )
    .unwrap();
    let o = crate::util::drape(
        dir.path(),
        &["render", "scene.toml", "-v", "--size", "80x0", "-o", "a.png"],
    );
    let e = crate::util::stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("read in units of 1e299") && e.contains("100.0% of texels with data"),
        "{e}"
    );
    // as a DEM: refused, naming the file
    let o = crate::util::drape(dir.path(), &["render", "--dem", "layer.tif", "-o", "b.png"]);
    let e = crate::util::stderr(&o);
    assert!(
        !o.status.success() && e.contains("layer.tif") && e.contains("past any terrain"),
        "{e}"
    );
    assert!(!dir.path().join("b.png").exists());
}
